"""The one shape of the errors a PLC reply reports: a code and a message.

A refused PLC request (:class:`swpd.plc.PlcError`), a guided motion that could not be done
(:class:`swpd.motion.MotionError`), an automatic calibration or a calibration check that
could not be made (:class:`swpd.calib.autocal.AutoCalError`,
:class:`swpd.calib.check.CheckError`) all end as ``ERR <code> <message>``; they derive from
:class:`CodedError`, so the daemon turns any of them into the reply in one place.
"""

from __future__ import annotations


class CodedError(Exception):
    """An error with a PLC error ``code`` (protocols/plc.md) and a one-line ``message``.

    ``str()`` is the message. The subclasses say what failed; :class:`swpd.plc.PlcError`
    also refuses a code protocols/plc.md does not list.
    """

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


__all__ = ["CodedError"]
