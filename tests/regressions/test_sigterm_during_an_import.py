"""Regression: a SIGTERM that lands while the build imports OCC first came out as a traceback
and exit 1 (the extension module's initialisation turns the signal's exception into
``ImportError: initialization failed``), not the clean stop with exit 143. Seen on the run-up
example, whose motion stage is quick enough for the signal to meet the first OCC import."""

from __future__ import annotations

import argparse
import os
import signal
import time

from fabkernel import cli


def test_a_sigterm_swallowed_by_an_import_still_stops_cleanly(monkeypatch, capsys):
    def run(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        except BaseException as exc:  # what a C extension's failed initialisation does with it
            raise ImportError("initialization failed") from exc
        return 0

    parser = argparse.ArgumentParser()
    parser.set_defaults(run=run)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    assert cli.main([]) == 128 + signal.SIGTERM
    err = capsys.readouterr().err
    assert "SIGTERM" in err and "Traceback" not in err


def test_other_errors_still_raise(monkeypatch):
    def run(args):
        raise ImportError("a real missing module")

    parser = argparse.ArgumentParser()
    parser.set_defaults(run=run)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    try:
        cli.main([])
    except ImportError as exc:
        assert "real missing module" in str(exc)
    else:
        raise AssertionError("an ImportError without a SIGTERM must not be swallowed")
