"""The set-up tooling: tools/ensure_tex.sh installs what is missing (with stand-in Debian tools)."""

from __future__ import annotations

import os
import subprocess

from conftest import REPO

SCRIPT = REPO / "tools" / "ensure_tex.sh"


def _fake_bin(tmp_path, installed: bool):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    log = tmp_path / "apt.log"
    status = "install ok installed" if installed else "unknown ok not-installed"
    (bin_dir / "dpkg-query").write_text(f"#!/bin/sh\necho '{status}'\n")
    (bin_dir / "apt-get").write_text(f'#!/bin/sh\necho "$@" >> {log}\n')
    (bin_dir / "id").write_text("#!/bin/sh\necho 0\n")
    for f in bin_dir.iterdir():
        f.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}:/usr/bin:/bin")
    return env, log


def test_missing_packages_are_installed_and_announced(tmp_path):
    env, log = _fake_bin(tmp_path, installed=False)
    r = subprocess.run([str(SCRIPT)], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Installing the Debian packages the PDF needs" in r.stdout
    calls = log.read_text().splitlines()
    assert calls[0].startswith("update")
    assert "install" in calls[1] and "texlive-xetex" in calls[1] and "pandoc" in calls[1]


def test_present_packages_are_not_reinstalled(tmp_path):
    env, log = _fake_bin(tmp_path, installed=True)
    r = subprocess.run([str(SCRIPT)], env=env, capture_output=True, text=True)
    assert r.returncode == 0 and "present" in r.stdout
    assert not log.exists()
