"""Hostile input at the command line: one line on stderr, exit 2, nothing written."""

from __future__ import annotations

import pytest

from granmix.cli import main

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe\x00"


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_binary_config_file_is_one_line(command, tmp_path, capsys):
    cfg = tmp_path / "image.toml"
    cfg.write_bytes(BINARY)
    out = tmp_path / ("never.nc" if command == "run" else "never")
    with pytest.raises(SystemExit) as exc:
        main([command, "--config", str(cfg), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a text" in err[0], err
    assert not out.exists()
