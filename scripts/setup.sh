#!/usr/bin/env bash
# Set up gearsim's development environment in <repo>/.venv (idempotent).
#
#   bash scripts/setup.sh
#
# Steps (each is skipped when already done, so a second run takes seconds):
#   1. system packages (Debian/Ubuntu apt-get): libsundials-dev, gfortran, gcc,
#      and python3.11-venv / python3.11-dev when the interpreter is the system one;
#   2. the virtualenv .venv with Python 3.11;
#   3. build pins: a pip new enough for editable installs, and the build
#      constraints used for scikits.odes (numpy == the venv's numpy, cython<3,
#      setuptools<=64);
#   4. gearsim itself: pip install -e '.[test]' -c .ci/constraints.txt (pyproject.toml has
#      ranges; the constraints file pins the versions CI tests);
#   5. an optimised SUNDIALS: Debian's libsundials 6.4.1 is compiled without optimisation,
#      so scripts/build_sundials.sh builds the same version with -O2 from Debian's source
#      package (about 20 s, once, cached under ~/.cache/gearsim); if that cannot be done
#      the system's SUNDIALS is used;
#      then scikits.odes==2.7.0 (SUNDIALS CVODE), built against that SUNDIALS 6.x once and
#      cached as a wheel under ~/.cache/gearsim/wheels;
#   6. the numba cache warmed (scripts/warm_cache.py: every kernel compiled once).
# SUNDIALS / scikits.odes are optional: if they cannot be installed the script prints
# one warning line and goes on (gearsim falls back to SciPy), unless
# GEARSIM_REQUIRE_SUNDIALS=1, in which case it fails.  See docs/install.md.
#
# Environment knobs:
#   GEARSIM_REQUIRE_SUNDIALS=1   fail if scikits.odes cannot be installed
#   GEARSIM_SKIP_APT=1           never call apt-get (install system packages yourself)
#   GEARSIM_SKIP_WARM=1          do not warm the numba cache (step 6)
#   GEARSIM_WHEEL_CACHE=DIR      where the built scikits.odes wheel is kept
#   GEARSIM_SUNDIALS_BUILD=0     do not build the optimised SUNDIALS (use the system's)
#   GEARSIM_SUNDIALS_CACHE=DIR   where the optimised SUNDIALS is built (default ~/.cache/gearsim)
#   GEARSIM_CONSTRAINTS=FILE     pip constraints for step 4 (default .ci/constraints.txt;
#                                "none": only pyproject.toml's ranges)
#   SUNDIALS_INST / SUNDIALS_INCLUDEDIR / SUNDIALS_LIBDIR
#                                a SUNDIALS 6.x outside /usr (read by scikits.odes' build);
#                                setting one of them also skips the optimised build
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

VENV="$ROOT/.venv"
VPY="$VENV/bin/python"
ODES_VERSION="2.7.0"
REQUIRE_SUNDIALS="${GEARSIM_REQUIRE_SUNDIALS:-0}"
export DEBIAN_FRONTEND=noninteractive
export PIP_DISABLE_PIP_VERSION_CHECK=1

TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT

T_START=$EPOCHREALTIME
T_STEP=$EPOCHREALTIME
say() { echo "[setup] $*"; }
die() { echo "[setup] ERROR: $*" >&2; exit 1; }
step_done() {  # step_done "what happened": prints it with the seconds since the last step
    local now=$EPOCHREALTIME
    printf '[setup] %s (%s s)\n' "$1" "$(awk -v a="$now" -v b="$T_STEP" 'BEGIN { printf "%.1f", a - b }')"
    T_STEP=$now
}

# SUNDIALS / scikits.odes is optional unless GEARSIM_REQUIRE_SUNDIALS=1.
ODES_SKIP_REASON=""
sundials_unavailable() {  # sundials_unavailable "reason"
    if [[ "$REQUIRE_SUNDIALS" == "1" ]]; then
        die "scikits.odes (SUNDIALS) cannot be installed: $1 (GEARSIM_REQUIRE_SUNDIALS=1)"
    fi
    ODES_SKIP_REASON="$1"
}

# --------------------------------------------------------------------------- python
find_python() {
    local c
    for c in python3.11 python3; do
        if command -v "$c" >/dev/null 2>&1 &&
            "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' >/dev/null 2>&1; then
            "$c" -c 'import sys; print(sys.executable)'
            return 0
        fi
    done
    return 1
}

if [[ -x "$VPY" ]]; then
    "$VPY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' ||
        die "$VENV exists but is not Python 3.11 ($("$VPY" -V 2>&1)); remove it and rerun"
    PY=""
else
    PY="$(find_python)" || die "Python 3.11 is required: neither python3.11 nor python3 on PATH is 3.11 (scikits.odes 2.7.0 builds with numpy.distutils, which needs Python < 3.12)"
fi

# ------------------------------------------------------------------ system packages
# Packages needed only to build scikits.odes (optional), and for a Debian system
# Python the venv module (required).
ODES_APT=(libsundials-dev gfortran gcc libc6-dev cmake xz-utils)
CORE_APT=()
if [[ -n "$PY" && "$PY" == /usr/bin/* ]]; then
    "$PY" -c 'import ensurepip' >/dev/null 2>&1 || CORE_APT+=(python3.11-venv)
    "$PY" -c 'import os, sysconfig, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' ||
        ODES_APT+=(python3.11-dev)
fi

apt_missing() {  # prints the packages of "$@" that are not installed
    local p
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || echo "$p"
    done
}

apt_install() {  # apt_install pkg...; returns non-zero on failure
    local sudo=()
    if [[ "$(id -u)" != "0" ]]; then
        command -v sudo >/dev/null 2>&1 || { echo "not root and no sudo" >&2; return 1; }
        sudo=(sudo)
    fi
    { "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
        "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -qq --no-install-recommends "$@"; } >"$TMP/apt.log" 2>&1 ||
        { tail -n 5 "$TMP/apt.log" >&2 2>/dev/null; return 1; }
}

if [[ "${GEARSIM_SKIP_APT:-0}" == "1" ]]; then
    step_done "system packages: skipped (GEARSIM_SKIP_APT=1)"
elif ! command -v dpkg-query >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
    step_done "system packages: not a Debian/Ubuntu system, install SUNDIALS 6.x and gfortran yourself (docs/install.md)"
else
    mapfile -t missing_core < <(apt_missing "${CORE_APT[@]}")
    mapfile -t missing_odes < <(apt_missing "${ODES_APT[@]}")
    if ((${#missing_core[@]} + ${#missing_odes[@]} == 0)); then
        step_done "system packages: already installed ($(echo ${ODES_APT[*]} ${CORE_APT[*]}))"
    else
        say "apt-get install ${missing_core[*]} ${missing_odes[*]}"
        if ! apt_install "${missing_core[@]}" "${missing_odes[@]}"; then
            ((${#missing_core[@]} == 0)) || die "could not install ${missing_core[*]} (needed for the venv)"
            sundials_unavailable "apt-get install ${missing_odes[*]} failed"
        fi
        step_done "system packages: installed ${missing_core[*]} ${missing_odes[*]}"
    fi
fi

# ---------------------------------------------------------------------- virtualenv
if [[ -n "$PY" ]]; then
    "$PY" -m venv "$VENV" || die "'$PY -m venv $VENV' failed (on Debian: apt-get install python3.11-venv)"
    step_done "venv: created $VENV with $("$VPY" -V 2>&1)"
else
    step_done "venv: $VENV already there ($("$VPY" -V 2>&1))"
fi

# ---------------------------------------------------------------------- build pins
# Editable installs of a pyproject.toml project need pip >= 21.3 (PEP 660).
if ! "$VPY" -c 'import sys, pip; v = tuple(int(x) for x in pip.__version__.split(".")[:2]); sys.exit(v < (21, 3))' 2>/dev/null; then
    "$VPY" -m pip install -q --upgrade "pip>=23.1" >"$TMP/pip-upgrade.log" 2>&1 ||
        { tail -n 20 "$TMP/pip-upgrade.log" >&2; die "could not upgrade pip in $VENV"; }
fi
step_done "build pins: pip $("$VPY" -m pip --version | awk '{print $2}')"

# -------------------------------------------------------------------- gearsim itself
# Reinstall only when pyproject.toml or the constraints changed since the last successful install.
CONSTRAINTS="${GEARSIM_CONSTRAINTS:-$ROOT/.ci/constraints.txt}"
CONSTRAINT_ARGS=()
if [[ "$CONSTRAINTS" != "none" ]]; then
    [[ -f "$CONSTRAINTS" ]] || die "constraints file $CONSTRAINTS not found (GEARSIM_CONSTRAINTS=none installs without one)"
    CONSTRAINT_ARGS=(-c "$CONSTRAINTS")
fi
STAMP="$VENV/.gearsim-install-stamp"
want_stamp="$(cat pyproject.toml ${CONSTRAINT_ARGS[1]:+"${CONSTRAINT_ARGS[1]}"} | sha256sum | cut -d' ' -f1) $ROOT"
if [[ -f "$STAMP" && "$(cat "$STAMP")" == "$want_stamp" ]] &&
    "$VPY" -c 'import gearsim, solvers, pytest, hypothesis, tomli_w, distributed' >/dev/null 2>&1; then
    step_done "gearsim: already installed (pyproject.toml unchanged)"
else
    "$VPY" -m pip install -e '.[test]' "${CONSTRAINT_ARGS[@]}" >"$TMP/pip-install.log" 2>&1 ||
        { tail -n 30 "$TMP/pip-install.log" >&2; die "pip install -e '.[test]' ${CONSTRAINT_ARGS[*]} failed"; }
    echo "$want_stamp" >"$STAMP"
    step_done "gearsim: pip install -e '.[test]' ${CONSTRAINT_ARGS[*]}"
fi

# ---------------------------------------------------------------------- scikits.odes
odes_smoke() {  # import and a tiny CVODE BDF solve, x' = -x
    "$VPY" - <<'EOF' >/dev/null 2>&1
import math
from scikits.odes import ode
def rhs(t, y, ydot):
    ydot[0] = -y[0]
sol = ode("cvode", rhs, old_api=False, rtol=1e-10, atol=1e-12).solve([0.0, 1.0], [1.0])
assert sol.flag == 0 and abs(sol.values.y[-1, 0] - math.exp(-1.0)) < 1e-6
EOF
}

odes_cvode_library() {  # prints the libsundials_cvode that scikits.odes' CVODE loads
    "$VPY" - <<'EOF' 2>/dev/null
import scikits.odes.sundials.cvode  # noqa: F401  (loads libsundials_cvode)
with open("/proc/self/maps") as f:
    paths = {line.split()[-1] for line in f if "libsundials_cvode." in line}
print(sorted(paths)[0] if paths else "")
EOF
}

# The optimised SUNDIALS (step 5): Debian's libsundials 6.4.1 is compiled at -O0 (its rules
# pass CMAKE_C_FLAGS=-fcommon, which drops dpkg's -O2), which costs CVODE about half its time
# per step on gearsim's modal models. scripts/build_sundials.sh builds the same version with
# -O2 from Debian's source package, cached; any failure keeps the system's SUNDIALS.
SUNDIALS_OPT=""
if [[ -n "${SUNDIALS_INST:-}${SUNDIALS_INCLUDEDIR:-}${SUNDIALS_LIBDIR:-}" ]]; then
    step_done "SUNDIALS: the one given by SUNDIALS_INST / SUNDIALS_INCLUDEDIR / SUNDIALS_LIBDIR"
elif [[ "${GEARSIM_SUNDIALS_BUILD:-1}" == "0" ]]; then
    step_done "SUNDIALS: the system's (GEARSIM_SUNDIALS_BUILD=0)"
elif [[ -n "$ODES_SKIP_REASON" ]]; then
    :  # apt-get already failed; the warning follows
else
    sundials_root="${GEARSIM_SUNDIALS_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/gearsim}"
    if SUNDIALS_OPT="$(PYTHON="$VPY" bash "$ROOT/scripts/build_sundials.sh" "$sundials_root" 2>"$TMP/sundials-build.err")"; then
        export SUNDIALS_INST="$SUNDIALS_OPT"
        step_done "SUNDIALS: optimised build $SUNDIALS_OPT ($(head -n 1 "$SUNDIALS_OPT/.gearsim-built"))"
    else
        SUNDIALS_OPT=""
        step_done "SUNDIALS: optimised build not possible ($(tail -n 1 "$TMP/sundials-build.err")); using the system's"
    fi
fi

sundials_version() {  # prints the SUNDIALS version found in the headers, or nothing
    local d
    for d in ${SUNDIALS_INCLUDEDIR:-} ${SUNDIALS_INST:+$SUNDIALS_INST/include} /usr/include /usr/local/include; do
        if [[ -f "$d/sundials/sundials_config.h" ]]; then
            sed -n 's/^#define SUNDIALS_VERSION "\(.*\)"/\1/p' "$d/sundials/sundials_config.h"
            return 0
        fi
    done
}

install_odes() {
    local sv nv cache whl pipopts
    sv="$(sundials_version)"
    [[ -n "$sv" ]] || { sundials_unavailable "SUNDIALS headers not found (apt-get install libsundials-dev)"; return; }
    [[ "$sv" == 6.* ]] || { sundials_unavailable "scikits.odes $ODES_VERSION needs SUNDIALS 6.x, found $sv"; return; }
    command -v gfortran >/dev/null 2>&1 || { sundials_unavailable "gfortran not found"; return; }
    command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || { sundials_unavailable "no C compiler"; return; }

    nv="$("$VPY" -c 'import numpy; print(numpy.__version__)')"
    cache="${GEARSIM_WHEEL_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/gearsim/wheels}"
    cache="$cache/scikits.odes-$ODES_VERSION-sundials-$sv${SUNDIALS_OPT:+-O2}-numpy-$nv-cp311-$(uname -m)"
    whl="$(ls "$cache"/scikits*odes-"$ODES_VERSION"-*.whl 2>/dev/null | head -n 1 || true)"
    if [[ -n "$whl" ]] && "$VPY" -m pip install -q --force-reinstall --no-deps --no-index "$whl" >/dev/null 2>&1 &&
        odes_smoke && odes_links_wanted; then
        step_done "scikits.odes: installed cached wheel $whl"
        return
    fi

    # Build constraints: the sdist pins setuptools<=64 and cython<3.0.0a8 but not numpy;
    # build against the venv's numpy so the f2py/Cython extensions match it at run time.
    printf 'numpy==%s\ncython<3\nsetuptools<=64\n' "$nv" >"$TMP/odes-build-constraints.txt"
    local envpre=(env)
    if "$VPY" -m pip wheel --help | grep -q -- '--build-constraint'; then
        pipopts=(--build-constraint "$TMP/odes-build-constraints.txt")  # pip >= 25.3
    else
        pipopts=()  # older pip applies PIP_CONSTRAINT to the isolated build environment
        envpre=(env "PIP_CONSTRAINT=$TMP/odes-build-constraints.txt")
    fi
    if [[ -n "$SUNDIALS_OPT" ]]; then
        # link the optimised libraries by RPATH, ahead of the system's in /usr/lib
        envpre+=("LDFLAGS=${LDFLAGS:+$LDFLAGS }-Wl,-rpath,$SUNDIALS_OPT/lib")
    fi
    say "building scikits.odes==$ODES_VERSION against SUNDIALS $sv${SUNDIALS_OPT:+ (optimised, $SUNDIALS_OPT)}, numpy $nv (about 1 min)"
    local log="$VENV/scikits-odes-build.log"
    if ! "${envpre[@]}" "$VPY" -m pip wheel -v --no-deps --no-cache-dir "${pipopts[@]}" \
        -w "$TMP/wheel" "scikits.odes==$ODES_VERSION" >"$log" 2>&1; then
        grep -E 'Error|error:' "$log" | tail -n 5 >&2 || true
        sundials_unavailable "building scikits.odes==$ODES_VERSION failed (log: $log)"
        return
    fi
    whl="$(ls "$TMP"/wheel/scikits*odes-"$ODES_VERSION"-*.whl | head -n 1)"
    if mkdir -p "$cache" 2>/dev/null && cp "$whl" "$cache/"; then
        whl="$cache/$(basename "$whl")"
    fi
    if ! "$VPY" -m pip install -q --force-reinstall --no-deps --no-index "$whl" >/dev/null 2>&1 || ! odes_smoke; then
        sundials_unavailable "scikits.odes==$ODES_VERSION built but does not import or solve"
        return
    fi
    odes_links_wanted || echo "[setup] note: scikits.odes loads $(odes_cvode_library), not the optimised $SUNDIALS_OPT" >&2
    step_done "scikits.odes: built and installed $(basename "$whl") ($(odes_cvode_library))"
}

odes_links_wanted() {  # the installed scikits.odes loads the SUNDIALS this run wants
    [[ -z "$SUNDIALS_OPT" ]] && return 0
    [[ "$(odes_cvode_library)" == "$SUNDIALS_OPT"/lib/* ]]
}

if odes_smoke && odes_links_wanted; then
    step_done "scikits.odes: already installed ($(odes_cvode_library))"
elif [[ -n "$ODES_SKIP_REASON" ]]; then
    :  # apt-get already failed; the warning follows
else
    install_odes
fi
if [[ -n "$ODES_SKIP_REASON" ]]; then
    echo "WARNING: scikits.odes (SUNDIALS CVODE) not installed: $ODES_SKIP_REASON; gearsim will use its SciPy ODE backend (GEARSIM_REQUIRE_SUNDIALS=1 makes this an error)" >&2
fi

# ------------------------------------------------------------------- numba cache
# Compile every numba kernel once (scripts/warm_cache.py: the demo's report, DTE with each
# backend, run-ups), so that no later command pays the compilation; a stamp makes a second
# run a no-op. GEARSIM_SKIP_WARM=1 skips it.
if [[ "${GEARSIM_SKIP_WARM:-0}" == "1" ]]; then
    step_done "numba cache: skipped (GEARSIM_SKIP_WARM=1)"
else
    warm_msg="$(MPLBACKEND=Agg "$VPY" "$ROOT/scripts/warm_cache.py" --quiet | tail -n 1)" ||
        warm_msg="numba cache: scripts/warm_cache.py failed (kernels compile on first use)"
    step_done "$warm_msg"
fi

T_STEP=$T_START
step_done "done: $VENV ready"
