"""The README's quick start runs as printed (the first python block), and the README stays
a product page (at most 12 KB; long sections live in docs/)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_is_short():
    assert README.stat().st_size <= 12 * 1024, README.stat().st_size


def test_quick_start_runs_as_printed(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    quick = blocks[0]
    assert len(quick.strip().splitlines()) <= 15
    exec(compile(quick, "README quick start", "exec"), {})
    out = capsys.readouterr().out.split()
    assert out[0] in ("True", "False") and out[1] in ("True", "False")
