"""``fabkernel inspect``: the report, the plot, and one-line errors without a traceback."""

from __future__ import annotations

import json
import subprocess
import sys

import matplotlib.image as mpimg
import pytest

from fabkernel.cli import main, sample_path


def test_bundled_sample_is_the_cmu_recording(cmu_path):
    assert sample_path().read_bytes() == cmu_path.read_bytes()
    credit = (sample_path().parent / "CREDIT.txt").read_text()
    assert "mocap.cs.cmu.edu" in credit and "NSF EIA-0196217" in credit


def test_inspect_sample_reports_and_plots(tmp_path, capsys):
    assert main(["inspect", "--sample", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "120 Hz, 810 frames, 6.750 s, units mm" in out
    assert "*LHEE" in out and "Male:LHEE" in out
    img = mpimg.imread(tmp_path / "85_02_markers.png")
    assert img.shape[0] > 400 and img.shape[1] > 800


def test_inspect_json_for_hdm(hdm_path, tmp_path, capsys):
    assert main(["inspect", str(hdm_path), "--png", str(tmp_path / "h.png"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frames"] == 3990 and data["purged"] == ["*0", "*1", "*2"]
    assert len(data["markers"]) == 41
    lhee = next(m for m in data["markers"] if m["label"] == "LHEE")
    assert lhee["raw_label"] == "meinard:LHEE" and lhee["design"] and lhee["stillness"]
    assert 0 < lhee["filter_p95_mm"] <= lhee["filter_max_mm"]
    assert (tmp_path / "h.png").stat().st_size > 10_000


@pytest.mark.parametrize("content", [b"", b"hello, not a c3d\n" * 100])
def test_bad_file_is_one_line_without_traceback(tmp_path, content):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(content)
    out_dir = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "fabkernel.cli", "inspect", str(bad), "-o", str(out_dir)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fabkernel: error:") and "bad.c3d" in lines[0]
    assert "Traceback" not in r.stderr
    assert not out_dir.exists()  # nothing half-written


def test_bad_label_argument(tmp_path, capsys):
    assert main(["inspect", "--sample", "--label", "nonsense", "-o", str(tmp_path)]) == 2
    assert "RAW=LABEL" in capsys.readouterr().err
