"""The README's examples, run exactly as written, from a clean virtualenv.

A new virtualenv gets the package as a user would get it from ``pip install '.[viz,torch]'``
(the wheel built from this checkout, then installed with its dependencies from PyPI). Every
```` ```python ```` and ```` ```bash ```` block of README.md then runs in order, in a fresh
folder beside which ``../shared/data`` is the real data, with the virtualenv's ``bin`` first on
PATH (so ``humomo`` and ``python`` are its own). Blocks preceded by
``<!-- readme-test: skip (reason) -->`` are not run (the set-up commands themselves, the
benchmarks).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import SHARED_DATA

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

_FENCE = re.compile(r"^```(\w*)\s*$")
_SKIP = re.compile(r"<!--\s*readme-test:\s*skip\b")


def readme_blocks(text: str) -> list[tuple[int, str, str, bool]]:
    """``(line, language, code, skipped)`` of every fenced block, in order."""
    lines = text.splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        lang, start = m.group(1), i + 1
        j = start
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        prev = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
        out.append((start, lang, "\n".join(lines[start:j]) + "\n", bool(_SKIP.search(prev))))
        i = j + 1
    return out


def test_readme_blocks_are_found_and_marked():
    blocks = readme_blocks(README.read_text())
    run = [b for b in blocks if b[1] in ("python", "bash") and not b[3]]
    skipped = [b for b in blocks if b[3]]
    # The set-up commands and the benchmarks are the only skipped blocks, and they say why.
    assert len(skipped) == 2 and any("make demo" in b[2] for b in skipped)
    assert len(run) >= 10
    assert any("humomo predict" in b[2] for b in run) and any("humomo.dtw" in b[2] for b in run)


@pytest.fixture(scope="module")
def clean_venv(tmp_path_factory):
    if not (SHARED_DATA / "MANIFEST.md").exists():
        pytest.skip(f"the shared datasets are not at {SHARED_DATA}")
    if shutil.which("cargo") is None:
        pytest.skip("cargo is needed to build the wheel")
    tmp = tmp_path_factory.mktemp("readme")
    wheels = tmp / "wheels"
    # The wheel `pip install .` would build (built by this interpreter, so cargo reuses the
    # checkout's release build instead of compiling the extension again for a new interpreter).
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(ROOT)],
                   check=True, timeout=1800)
    (wheel,) = wheels.glob("humomo-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True, timeout=300)
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", f"{wheel}[viz,torch]"],
                   check=True, timeout=1800)
    yield venv
    # About 6 GB with torch: not kept among pytest's retained temporary folders.
    shutil.rmtree(tmp, ignore_errors=True)


def test_readme_examples_run_as_written(clean_venv, tmp_path):
    # ../shared/data from the working folder is the real data, as beside a checkout.
    work = tmp_path / "work"
    work.mkdir()
    (tmp_path / "shared").symlink_to(SHARED_DATA.parent, target_is_directory=True)
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "HUMOMO_MODELS_DIR", "ORT_DYLIB_PATH")}
    env["PATH"] = f"{clean_venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    failures, ran = [], 0
    for k, (line, lang, code, skipped) in enumerate(readme_blocks(README.read_text())):
        if skipped or lang not in ("python", "bash"):
            continue
        script = work / f"block{k}.{'py' if lang == 'python' else 'sh'}"
        script.write_text(code)
        cmd = [str(clean_venv / "bin" / "python"), str(script)] if lang == "python" else ["bash", "-euo", "pipefail", str(script)]
        r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=900)
        ran += 1
        if r.returncode != 0:
            failures.append(f"README.md:{line} ({lang}) exit {r.returncode}\n{code}\n--- stdout\n{r.stdout[-2000:]}\n--- stderr\n{r.stderr[-4000:]}")
    assert ran >= 10
    assert not failures, "\n\n".join(failures)
    # What the examples promise to write is there.
    for name in ("A.npy", "B.npy", "past.npy", "future.npy", "run.json", "walk.gif", "kp.png", "cmp.gif"):
        assert (work / name).is_file(), name
    assert (work / "runs" / "mine" / "last.pt").is_file()
