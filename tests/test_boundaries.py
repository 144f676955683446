"""The rooms' import rules: fsw never imports simhost; simhost uses only fsw's published interface."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = {"fsw.interface", "fsw.params", "fsw.paramdef", "fsw.launch", "fsw.icd", "fsw.icd.codec",
             "fsw.icd.busload", "fsw.rig",  # the ICD (its frames, codec and bus-load arithmetic) and the rig link
             # the default recovery policy as data and its evaluation: a harness predicts a fault's recovery
             # from the same rows the flight software flies (simhost.faults.expectations), not a copy
             "fsw.recovery_policy"}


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


# Attribute names that are a public API although they start with an underscore.
# pymavlink's messages carry their tlog time as ``_timestamp``, which mavutil's own tools read that way.
_PUBLIC_UNDERSCORE = {"_asdict", "_replace", "_fields", "_make", "_field_defaults", "_exit", "_getframe",
                      "_timestamp"}


def _own_private_names(tree: ast.AST) -> set[str]:
    """The private names a module defines itself: functions, classes, module names, ``self._x``/``cls._x``
    assignments and ``__slots__`` strings."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
              and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            names.add(node.value)
    return names


def foreign_private_uses(package: str) -> list[str]:
    """``obj._name`` where ``obj`` is not ``self``/``cls`` and the module does not define ``_name`` itself:
    a reach into another module's class."""
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        own = _own_private_names(tree)
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
                continue
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            if node.attr not in own and node.attr not in _PUBLIC_UNDERSCORE:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: .{node.attr}")
    return found


def test_no_module_uses_another_modules_private_members():
    """Components meet on their declared ports: no module of fsw, simhost, hil_tests or tests reaches into a
    private member (``_x``) of a class defined in another module. (tools/missions is left out: its scripts
    are written against MAVSDK-Python as its own examples are, which read ``error._result``.)"""
    offenders = [use for package in ("fsw", "simhost", "hil_tests", "tests") for use in foreign_private_uses(package)]
    assert offenders == []
