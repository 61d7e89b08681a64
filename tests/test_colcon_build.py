"""The workspace builds with colcon (from PyPI) into a fresh folder, entry points and all."""

import configparser
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').exists())


def console_scripts(pkg: str) -> list[str]:
    text = (SRC / pkg / 'setup.py').read_text()
    return [line.split('=')[0].strip().strip("'\"") for line in text.splitlines()
            if ' = ' in line and ':main' in line]


def test_every_package_routes_scripts_to_lib():
    assert PACKAGES == ['auv_bag', 'auv_bench', 'auv_bringup', 'auv_campaign', 'auv_common',
                        'auv_control', 'auv_formation', 'auv_nav', 'auv_planner', 'auv_sim',
                        'auv_viz']
    for pkg in PACKAGES:
        cfg = configparser.ConfigParser()
        cfg.read(SRC / pkg / 'setup.cfg')
        assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'
        assert (SRC / pkg / 'resource' / pkg).exists()
        assert '<package format="3">' in (SRC / pkg / 'package.xml').read_text()


def test_colcon_build_into_a_temporary_folder(tmp_path):
    colcon = Path(sys.executable).parent / 'colcon'
    # No byte-compiling of the installed modules (setuptools' install_lib skips it when Python
    # writes no bytecode): an interpreter compiles them on first import anyway, and nothing
    # below reads a .pyc, so the build does less work and installs the same files otherwise.
    env = {**os.environ, 'PYTHONDONTWRITEBYTECODE': '1'}
    result = subprocess.run(
        [str(colcon), '--log-base', str(tmp_path / 'log'), 'build', '--base-paths', str(SRC),
         '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    for pkg in PACKAGES:
        base = tmp_path / 'install' / pkg
        assert (base / 'share' / pkg / 'package.xml').exists()
        for script in console_scripts(pkg):
            assert (base / 'lib' / pkg / script).exists(), f'{pkg}: {script} not installed'
    assert sum(len(console_scripts(p)) for p in PACKAGES) >= 14
    assert (tmp_path / 'install' / 'auv_bringup' / 'share' / 'auv_bringup' / 'missions'
            / 'paper-rich-different-sources.yaml').exists()
    assert (tmp_path / 'install' / 'auv_planner' / 'share' / 'auv_planner' / 'scenarios'
            / 'paper-rich.yaml').exists()
