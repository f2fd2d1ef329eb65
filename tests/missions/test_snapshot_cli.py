"""``cogskills snapshot``: a real headless picture of the valve scene."""

from __future__ import annotations

import numpy as np
from PIL import Image

from cogskills.cli import main


def test_snapshot_writes_a_picture_of_the_scene(tmp_path, capsys):
    out = tmp_path / "valve.png"
    assert main(["snapshot", "valve", str(out), "--size", "160x100"]) == 0
    assert str(out) in capsys.readouterr().out
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (100, 160, 3)
    # not a blank frame: the yellow hull and panel differ from the background
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_snapshot_rejects_a_bad_size(tmp_path, capsys):
    assert main(["snapshot", "valve", str(tmp_path / "x.png"), "--size", "big"]) == 2
    assert "--size must be WIDTHxHEIGHT" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
