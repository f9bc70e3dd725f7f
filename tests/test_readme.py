"""The README's Python API example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_python_api_example_runs():
    text = README.read_text()
    section = text[text.index("## Using the Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    vf = namespace["vf"]
    assert namespace["run"].time[-1] == 2e-4
    assert abs(namespace["e"] - 1.9557) < 1e-4
    assert namespace["F_c"].shape == (3, *namespace["grid"].shape)
    assert isinstance(namespace["grid"], vf.Grid)
