"""The rooms' import rules: fsw never imports simhost; simhost uses only fsw's published interface."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = {"fsw.interface", "fsw.params", "fsw.paramdef", "fsw.launch", "fsw.icd", "fsw.icd.codec",
             "fsw.rig"}  # the ICD and the rig link are published


def imports(package: str) -> dict[str, set[str]]:
    found = {}
    for path in (ROOT / package).rglob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module)
        found[str(path.relative_to(ROOT))] = names
    return found


def test_fsw_never_imports_simhost():
    """fsw must be replaceable by someone else's flight software: it knows nothing of the simulator."""
    offenders = {f: sorted(n for n in names if n.split(".")[0] == "simhost") for f, names in imports("fsw").items()}
    assert not {f: n for f, n in offenders.items() if n}


def test_simhost_uses_only_the_published_interface():
    """simhost reaches fsw only through fsw.interface, fsw.params, fsw.paramdef, fsw.launch and the CAN ICD."""
    offenders = {f: sorted(n for n in names if n.split(".")[0] == "fsw" and n not in PUBLISHED)
                 for f, names in imports("simhost").items()}
    assert not {f: n for f, n in offenders.items() if n}
