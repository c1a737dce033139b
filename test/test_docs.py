"""The documentation tells the truth about the code: every module is in the module table of
doc/api.md, and every parameter each node declares is in doc/interface.md with its type and default,
read from the nodes themselves (each started in this process with its defaults)."""

import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "doc"
README_LIMIT = 20_000  # bytes: the README is the way in; the reference lives in doc/


def _table_rows(text: str):
    """The cells of every table row of ``text`` that starts with a backticked name."""
    for line in text.splitlines():
        if line.startswith("| `"):
            yield [c.strip() for c in line.strip().strip("|").split("|")]


def _names(cell: str) -> list:
    """The backticked names of a first cell; ``.x`` after ``pkg.y`` is ``pkg.x``."""
    out, base = [], None
    for item in re.findall(r"`([^`]+)`", cell):
        if item.startswith(".") and base:
            out.append(base + item)
        else:
            base = item.rsplit(".", 1)[0]
            out.append(item)
    return out


def test_every_module_is_in_the_module_table():
    named = {n for row in _table_rows((DOC / "api.md").read_text()) for n in _names(row[0])}
    modules = {
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in (ROOT / "flexmove_ros").rglob("*.py")
        if p.name != "__init__.py"
    }
    assert not modules - named, f"modules missing from doc/api.md: {sorted(modules - named)}"
    assert not {n for n in named if n.startswith("flexmove_ros.")} - modules, (
        "doc/api.md names modules that do not exist"
    )


def test_the_readme_is_short_and_links_what_it_left_out():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.encode()) <= README_LIMIT
    for doc in DOC.glob("*.md"):
        assert f"doc/{doc.name}" in readme, f"the README does not link doc/{doc.name}"
    for link in re.findall(r"\]\((doc/[^)#]+)", readme):
        assert (ROOT / link).is_file(), link


def test_every_link_between_the_docs_lands():
    def anchors(text):
        return {
            re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in re.findall(r"(?m)^#+ (.+)$", text)
        }

    files = [ROOT / "README.md", *DOC.glob("*.md")]
    for f in files:
        text = f.read_text()
        for target, anchor in re.findall(r"\]\(([^)#:\s]*)(?:#([^)\s]+))?\)", text):
            dest = (f.parent / target).resolve() if target else f
            assert dest.exists(), (f.name, target)
            if anchor and dest.suffix == ".md":
                assert anchor in anchors(dest.read_text()), (f.name, target, anchor)


RCLPY_OWN = ("use_sim_time", "start_type_description_service")  # every rclpy node's, documented by ROS
ROS_TYPES = {bool: "bool", int: "int", float: "double", str: "string"}


def _declared():
    """``{node: {name: value}}`` of every parameter each node declares, from a node started here
    with its defaults (the simulated accelerometer, the monitor, the recorder writing nowhere)."""
    from rosutil import node_here, rclpy_here

    from flexmove_ros.nodes.accelerometer.node import AccelerometerNode
    from flexmove_ros.nodes.monitor.node import MonitorNode
    from flexmove_ros.nodes.planner.node import PlannerNode
    from flexmove_ros.nodes.recorder import RecorderNode

    out = {}
    with rclpy_here():
        for name, cls in (
            ("planner", PlannerNode),
            ("accelerometer", AccelerometerNode),
            ("monitor", MonitorNode),
            ("recorder", RecorderNode),
        ):
            with node_here(cls) as node:
                out[name] = {p: v.value for p, v in node._parameters.items() if p not in RCLPY_OWN}
    return out


def _ros_type(value) -> str:
    if isinstance(value, (list, tuple)):
        kinds = {ROS_TYPES[type(v)] for v in value} or {"string"}
        return f"{kinds.pop()}[]"
    return ROS_TYPES[type(value)]


def _split_defaults(cell: str, n: int) -> list:
    """``n`` defaults from a cell that lists one per name, split at top-level commas; ``[x]`` times 3
    (the reference's shorthand) is ``[x, x, x]``."""
    cell = cell.strip("`")
    if n == 1:
        return [cell]
    parts, depth, cur = [], 0, ""
    for ch in cell:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    parts.append(cur.strip())
    return parts if len(parts) == n else [None] * n


def _matches(text: str | None, value) -> bool:
    if text is None:
        return True  # one default for several names: the row says so in words
    text = text.strip().strip("`").strip()
    m = re.fullmatch(r"\[(.+)\]\u00d7(\d+)", text)  # [x] times n
    if m:
        text = "[" + ", ".join([m[1]] * int(m[2])) + "]"
    if isinstance(value, bool):
        return text == str(value).lower()
    if isinstance(value, (int, float)):
        try:
            return math.isclose(float(text), value, rel_tol=1e-9, abs_tol=1e-12)
        except ValueError:
            return False
    if isinstance(value, str):
        none = ("''", '""', "\u2013", "(empty)")  # an en dash among them
        return text.strip("'\"") == value or (value == "" and text in none)
    if isinstance(value, (list, tuple)):
        items = [t.strip().strip("'\"") for t in text.strip("[]").split(",") if t.strip()]
        if len(items) != len(value):
            return False
        return all(_matches(t, v) for t, v in zip(items, value))
    return False


def reference_problems(doc: str, declared: dict) -> list:
    """What ``doc`` (the interface reference) gets wrong about ``declared`` (``{node: {name: value}}``)."""
    rows = {}  # (node, or None for the shared robot file, name) -> (type, default cell)
    for section in re.split(r"(?m)^(?=### )", doc):
        m = re.match(r"### (?:Node `(\w+)`|Recording: `(\w+)`)", section)
        node = (m[1] or m[2]) if m else None
        for row in _table_rows(section):
            if len(row) < 4:
                continue
            names = [n for n in _names(row[0]) if re.fullmatch(r"[\w.]+", n)]
            for name, default in zip(names, _split_defaults(row[3], len(names))):
                rows[(node, name)] = (row[1], default)
    problems = []
    for node, params in declared.items():
        for name, value in sorted(params.items()):
            found = rows.get((node, name)) or rows.get((None, name))
            if found is None:
                problems.append(f"{node}: {name} is not in doc/interface.md")
                continue
            kind, default = found
            if _ros_type(value) not in kind and not (isinstance(value, list) and kind.endswith("]")):
                problems.append(f"{node}: {name} is {_ros_type(value)}, the reference says {kind!r}")
            elif not _matches(default, value):
                problems.append(f"{node}: {name} defaults to {value!r}, the reference says {default!r}")
    return problems


@pytest.fixture(scope="module")
def declared():
    return _declared()


def test_every_declared_parameter_is_in_the_interface_reference_with_its_type_and_default(declared):
    problems = reference_problems((DOC / "interface.md").read_text(), declared)
    assert not problems, "\n".join(problems)


def test_a_parameter_left_out_or_with_another_default_is_named(declared):
    doc = (DOC / "interface.md").read_text()
    row = next(line for line in doc.splitlines() if line.startswith("| `max_stall` |"))
    assert reference_problems(doc.replace(row + "\n", ""), declared) == [
        "planner: max_stall is not in doc/interface.md"
    ]
    cells = row.split("|")
    cells[4] = " 123.5 "
    assert reference_problems(doc.replace(row, "|".join(cells)), declared) == [
        f"planner: max_stall defaults to {declared['planner']['max_stall']!r}, the reference says '123.5'"
    ]
