"""swpd.errors: the PLC-coded errors share one base and one (code, message) shape."""

from __future__ import annotations

import pytest

from swpd.calib.autocal import AutoCalError
from swpd.calib.check import CheckError
from swpd.errors import CodedError
from swpd.motion import MotionError
from swpd.plc import ERROR_CODES, PlcError


@pytest.mark.parametrize("cls", [PlcError, MotionError, AutoCalError, CheckError])
def test_each_coded_error_has_the_code_and_the_message(cls):
    exc = cls("ROBOT", "the link failed: no answer in 1.0 s")
    assert isinstance(exc, CodedError) and isinstance(exc, Exception)
    assert (exc.code, exc.message) == ("ROBOT", "the link failed: no answer in 1.0 s")
    assert str(exc) == exc.message and exc.args == (exc.message,)
    with pytest.raises(CodedError) as caught:   # one except clause catches all four
        raise exc
    assert caught.value is exc


def test_a_plc_error_still_refuses_a_code_the_protocol_does_not_list():
    assert "WOBBLY" not in ERROR_CODES
    with pytest.raises(ValueError, match="WOBBLY"):
        PlcError("WOBBLY", "x")
    assert PlcError("DOUBT", "ray gap 3.1 mm").reply().line() == "ERR DOUBT ray gap 3.1 mm"


def test_the_other_coded_errors_are_not_plc_errors():
    """A motion or calibration failure is not a refused request: code that catches PlcError
    (the request parser's callers) does not swallow them."""
    for exc in (MotionError("TIMEOUT", "t"), AutoCalError("CALIB", "c"), CheckError("NODATA", "n")):
        assert not isinstance(exc, PlcError)
