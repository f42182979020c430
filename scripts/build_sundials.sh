#!/usr/bin/env bash
# Build an optimised SUNDIALS 6.x from Debian's own source package (called by scripts/setup.sh).
#
#   bash scripts/build_sundials.sh PREFIX_ROOT
#
# Prints one line, the install prefix (PREFIX_ROOT/sundials-<version>-O2-<arch>), and exits 0;
# on any failure prints the reason on stderr and exits non-zero (setup.sh then keeps the
# system's SUNDIALS).
#
# Why: Debian 12's libsundials 6.4.1 is compiled without optimisation. Its debian/rules passes
# -DCMAKE_C_FLAGS=-fcommon, and CMake then drops the -O2 of dpkg's CFLAGS, so CVODE's own
# vector operations, Krylov loop and step control run at -O0. For gearsim's modal CVODE path
# (benchmarks/ode_gear.py) that is about half the time per step; built with -O2 the same
# SUNDIALS version takes it from ~136 to ~65 us per step at 91 modes (docs/performance.md).
#
# How: the source package comes from the mirror the system's apt already uses, through a
# private apt configuration in a temporary folder (deb-src twins of the system's Debian
# entries; the system's own apt lists, cache and sources are not touched). Only the upstream
# tarball is used (Debian's patches concern multiarch paths, PETSc and tests). CMake builds the
# libraries scikits.odes links (cvode, cvodes, ida, idas, the serial vector, the matrices and
# linear solvers) as shared libraries with an RPATH to their own folder, no LAPACK (as Debian),
# 64-bit indices and double precision (as Debian, so the same scikits.odes configuration).
# A stamp file makes a second call a no-op.
set -euo pipefail

root="${1:?usage: build_sundials.sh PREFIX_ROOT}"
arch="$(uname -m)"
fail() { echo "build_sundials: $*" >&2; exit 1; }

# A finished build of any 6.x under this root: reuse it.
for done in "$root"/sundials-6.*-O2-"$arch"/.gearsim-built; do
    if [[ -f "$done" ]]; then
        dirname "$done"
        exit 0
    fi
done

{ mkdir -p "$root" 2>/dev/null && [[ -w "$root" ]]; } || fail "cannot write to $root"
command -v apt-get >/dev/null 2>&1 || fail "no apt-get (not a Debian/Ubuntu system)"
command -v cmake >/dev/null 2>&1 || fail "cmake not found (apt-get install cmake)"
command -v xz >/dev/null 2>&1 || fail "xz not found (apt-get install xz-utils)"
[[ -r /etc/os-release ]] || fail "/etc/os-release missing"
codename="$(. /etc/os-release && echo "${VERSION_CODENAME:-}")"
[[ -n "$codename" ]] || fail "no VERSION_CODENAME in /etc/os-release"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
apt_dir="$work/apt"
mkdir -p "$apt_dir/parts" "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial"
: >"$apt_dir/empty.list"

# deb-src twins of the system's deb entries for this release (deb822 .sources and one-line .list)
"${PYTHON:-python3}" - "$codename" "$apt_dir/parts/gearsim-src.sources" <<'PY' || fail "could not read the system's apt sources"
import glob, re, sys
codename, out = sys.argv[1], sys.argv[2]
stanzas = []
for path in sorted(glob.glob("/etc/apt/sources.list.d/*.sources")):
    with open(path) as f:
        for block in re.split(r"\n\s*\n", f.read()):
            fields = {}
            for line in block.splitlines():
                if line.strip().startswith("#") or ":" not in line or line[:1].isspace():
                    continue
                key, value = line.split(":", 1)
                fields[key.strip().lower()] = value.strip()
            if fields.get("enabled", "yes").lower() == "no":
                continue
            if "deb" not in fields.get("types", "").split():
                continue
            if codename not in fields.get("suites", "").split():
                continue
            if "main" not in fields.get("components", "").split():
                continue
            stanzas.append((fields["uris"].split(), fields.get("signed-by")))
for path in ["/etc/apt/sources.list"] + sorted(glob.glob("/etc/apt/sources.list.d/*.list")):
    try:
        lines = open(path).read().splitlines()
    except OSError:
        continue
    for line in lines:
        m = re.match(r"^\s*deb\s+(\[(?P<opts>[^\]]*)\]\s+)?(?P<uri>\S+)\s+(?P<suite>\S+)\s+(?P<comps>.*)$", line)
        if not m or m["suite"] != codename or "main" not in m["comps"].split():
            continue
        signed = re.search(r"signed-by=(\S+)", m["opts"] or "")
        stanzas.append(([m["uri"]], signed[1] if signed else None))
if not stanzas:
    sys.exit(f"no Debian 'deb ... {codename} main' entry in the system's apt sources")
with open(out, "w") as f:
    for uris, signed in stanzas:
        f.write(f"Types: deb-src\nURIs: {' '.join(uris)}\nSuites: {codename}\nComponents: main\n")
        if signed:
            f.write(f"Signed-By: {signed}\n")
        f.write("\n")
PY

apt_opts=(-o "Dir::Etc::SourceList=$apt_dir/empty.list" -o "Dir::Etc::SourceParts=$apt_dir/parts"
    -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir/cache" -o "APT::Sandbox::User=root")
apt-get "${apt_opts[@]}" update -qq >"$work/apt-update.log" 2>&1 || true
version="$(apt-cache "${apt_opts[@]}" showsrc sundials 2>/dev/null | sed -n 's/^Version: //p' | sort -V | tail -n 1)"
[[ -n "$version" ]] || fail "Debian's source package 'sundials' not found on the system's mirror ($(tail -n 1 "$work/apt-update.log" 2>/dev/null))"
upstream="${version#*:}"
upstream="${upstream%%+*}"
upstream="${upstream%%-*}"
[[ "$upstream" == 6.* ]] || fail "Debian's source package is SUNDIALS $upstream; scikits.odes 2.7.0 needs 6.x"

(cd "$work" && apt-get "${apt_opts[@]}" source --download-only -qq "sundials=$version" >"$work/apt-source.log" 2>&1) ||
    fail "apt-get source sundials=$version failed: $(tail -n 1 "$work/apt-source.log")"
tarball="$(ls "$work"/sundials_*.orig.tar.* 2>/dev/null | head -n 1)"
[[ -n "$tarball" ]] || fail "no upstream tarball in the source package"
mkdir -p "$work/src"
tar -xf "$tarball" -C "$work/src" --strip-components=1 || fail "could not unpack $tarball"

prefix="$root/sundials-$upstream-O2-$arch"
rm -rf "$prefix"
mkdir -p "$prefix" || fail "cannot create $prefix"
if ! {
    cmake -S "$work/src" -B "$work/build" \
        -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_FLAGS_RELEASE="-O2 -DNDEBUG" \
        -DCMAKE_INSTALL_PREFIX="$prefix" -DCMAKE_INSTALL_LIBDIR=lib \
        -DCMAKE_INSTALL_RPATH="$prefix/lib" \
        -DBUILD_SHARED_LIBS=ON -DBUILD_STATIC_LIBS=OFF \
        -DBUILD_CVODE=ON -DBUILD_CVODES=ON -DBUILD_IDA=ON -DBUILD_IDAS=ON \
        -DBUILD_ARKODE=OFF -DBUILD_KINSOL=OFF \
        -DSUNDIALS_INDEX_SIZE=64 -DSUNDIALS_PRECISION=double -DENABLE_LAPACK=OFF \
        -DEXAMPLES_ENABLE_C=OFF -DEXAMPLES_ENABLE_CXX=OFF -DEXAMPLES_INSTALL=OFF &&
        cmake --build "$work/build" -j "$(nproc)" && cmake --install "$work/build"
} >"$work/cmake.log" 2>&1; then
    tail -n 5 "$work/cmake.log" >&2
    rm -rf "$prefix"
    fail "the CMake build of SUNDIALS $upstream failed"
fi
[[ -f "$prefix/include/sundials/sundials_config.h" && -e "$prefix/lib/libsundials_cvode.so" ]] ||
    { rm -rf "$prefix"; fail "the build installed no libsundials_cvode"; }
echo "SUNDIALS $upstream (Debian source $version), -O2, built $(date -u +%Y-%m-%dT%H:%MZ)" >"$prefix/.gearsim-built"
echo "$prefix"
