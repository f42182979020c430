"""Whether a stored sweep's points have the carrier-frame terms of planetary sets.

The Coriolis and centripetal terms of the carrier frame (:func:`gearsim.assembly.lti.
carrier_frame_matrices`) change every response of a planetary set at speed, and whether a sweep
takes them depends on the code that computed it as well as on the case (older versions left
them out of some analyses), so a sweep's definition records the setting:
``definition["carrier_frame_terms"]`` (only for models with planetary sets: the definitions of
other models, and so their hashes, are as before, and their stores resume as they did).

The generic sweep engine knows none of this: :func:`gearsim.jobs.run_sweep` takes the record
as ``record=`` (entries added to the definition) and this module's check as ``reconcile=``
(:func:`reconciler`); :mod:`gearsim.analyses.hb_sweep.run` calls the check on its own store.

On resume (:func:`check_frame_record`):

* the stored setting differs from this run's: refused (its points would mix results with and
  without the terms);
* the stored definition has no record (written before it existed) and the model has planetary
  sets: refused, unless the caller states how the stored points were computed
  (``unrecorded_frame_terms=True`` or ``False``); a statement equal to this run's setting lets
  the run continue the store as it is, a different one is refused as a mismatch.
"""

from __future__ import annotations

from gearsim.errors import CaseError

KEY = "carrier_frame_terms"


def frame_record(model) -> dict:
    """``{"carrier_frame_terms": bool}`` for a model with planetary sets (whether its
    carrier-frame terms are in: ``G_frame`` of its LTI model set), ``{}`` otherwise (without
    assembling anything). ``model``: a :class:`gearsim.Model` or an LTI model."""
    if not getattr(model.case, "planetary", None):
        return {}
    lti = getattr(model, "lti", model)
    return {KEY: lti.G_frame is not None}


def _on(value) -> str:
    return "on" if value else "off"


def check_unrecorded_argument(value) -> None:
    """``unrecorded_frame_terms`` must be None, True or False."""
    if value is not None and not isinstance(value, bool):
        raise CaseError(f"unrecorded_frame_terms = {value!r}: True or False (how the stored "
                        f"points were computed), or None")


def check_frame_record(stored: dict, current: dict, where: str, unrecorded=None) -> bool:
    """Check the frame-term record of a stored definition against this run's.

    Parameters
    ----------
    stored, current : dict
        The stored and this run's sweep definitions.
    where : str
        The store or result, for messages.
    unrecorded : bool, optional
        For a store without the record: how its points were computed (the caller's word).

    Returns
    -------
    bool
        True when the stored definition has no record and the caller's statement matches this
        run (the store is then continued under its own definition); False when there is
        nothing to reconcile (records equal, or no planetary sets).

    Raises
    ------
    CaseError
        One line: the settings differ, or the record is missing and not vouched for.
    """
    check_unrecorded_argument(unrecorded)
    if KEY not in current:
        return False
    now = bool(current[KEY])
    if KEY in stored:
        if bool(stored[KEY]) != now:
            raise CaseError(f"resume: {where} was computed with the carrier-frame terms "
                            f"{_on(stored[KEY])}, this run has them {_on(now)} (planetary[]."
                            f"carrier_frame_terms); their points would mix: start again with "
                            f"overwrite=True, or give another out")
        return False
    if unrecorded is None:
        raise CaseError(f"resume: {where} was written before sweeps recorded the carrier-frame "
                        f"terms, so whether its points of this planetary model have them is "
                        f"unknown: start again with overwrite=True, or, if you know they were "
                        f"computed with the terms {_on(now)} as this run, resume with "
                        f"unrecorded_frame_terms={now}")
    if bool(unrecorded) != now:
        raise CaseError(f"resume: unrecorded_frame_terms={unrecorded} says the points of "
                        f"{where} were computed with the carrier-frame terms "
                        f"{_on(unrecorded)}, this run has them {_on(now)}; their points would "
                        f"mix: start again with overwrite=True")
    return True


def reconciler(unrecorded=None):
    """The ``reconcile`` hook of :func:`gearsim.jobs.run_sweep`:
    ``reconcile(stored, definition, where) -> bool`` is :func:`check_frame_record` with the
    caller's ``unrecorded`` statement (checked here, before any work)."""
    check_unrecorded_argument(unrecorded)

    def reconcile(stored: dict, definition: dict, where: str) -> bool:
        return check_frame_record(stored, definition, where, unrecorded)
    return reconcile


def without_record(definition: dict) -> dict:
    """The definition without the frame-term record (as written before it existed)."""
    return {k: v for k, v in definition.items() if k != KEY}
