"""sigint_guard: a failure raised after a SIGINT is reported as the interruption, any other failure as itself."""

import os
import signal

import pytest

from hai_analysis.validate import _interrupt


def test_a_failure_after_a_sigint_is_the_interruption():
    with pytest.raises(KeyboardInterrupt) as exc:
        with _interrupt.sigint_guard(defer=True):
            os.kill(os.getpid(), signal.SIGINT)          # remembered (deferred), not raised here
            raise RuntimeError("cannot release un-acquired lock")
    assert isinstance(exc.value.__cause__, RuntimeError)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_failure_without_a_sigint_stays_what_it_is():
    with pytest.raises(RuntimeError, match="a real error"):
        with _interrupt.sigint_guard(defer=False):
            raise RuntimeError("a real error")
