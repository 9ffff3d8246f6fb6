"""Directives that read the documentation's tables from the code itself.

``.. schema:: viscobond.components.bonds.Bonds`` renders one row per column of
``Bonds.schema`` (name, per-row shape, dtype, unit, default, check, flags,
description), so the documented columns are always the implemented ones.

``.. namespace::`` lists every name of ``viscobond.__all__``, grouped, with a
link to where it is documented.

Docstring section headings that napoleon does not know ("The scene",
"Cases", ...) become rubrics (``heading_rubrics``): a module docstring cannot
hold section titles inside an autodoc page.
"""

import importlib
import inspect
import re

from docutils.statemachine import StringList

import numpy as np
from docutils import nodes
from docutils.parsers.rst import Directive

HEADER = ("column", "shape", "dtype", "unit", "default", "check", "flags", "description")


def _default(column):
    if column.default is None:
        return "none"
    value = column.default
    if isinstance(value, float) and np.isinf(value):
        return "inf"
    if isinstance(value, float) and np.isnan(value):
        return "nan"
    return repr(value)


def _flags(column):
    out = []
    if column.accumulator:
        out.append("accumulator")
    if column.lazy:
        out.append("lazy")
    if column.refers:
        out.append(f"rows of {column.refers}")
    return ", ".join(out)


def _row(cells):
    row = nodes.row()
    for text in cells:
        entry = nodes.entry()
        entry += nodes.paragraph(text=text)
        row += entry
    return row


class SchemaDirective(Directive):
    required_arguments = 1
    has_content = False

    def run(self):
        module, _, name = self.arguments[0].rpartition(".")
        table = getattr(importlib.import_module(module), name)
        group = nodes.tgroup(cols=len(HEADER))
        for width in (14, 6, 7, 7, 9, 12, 12, 33):
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        head += _row(HEADER)
        group += head
        body = nodes.tbody()
        for c in table.schema:
            shape = "×".join(map(str, c.shape)) if c.shape else "scalar"
            body += _row((c.name, shape, np.dtype(c.dtype).name, c.unit, _default(c),
                          c.check or "", _flags(c), c.doc))
        group += body
        table_node = nodes.table(classes=["schema"])
        table_node += group
        return [table_node]


#: namespace groups: (title, test on (name, object, module of the object))
GROUPS = (
    ("Tables", lambda name, obj, mod: mod.startswith(("viscobond.components",
                                                      "viscobond.engine.table"))
     and not _is_error(obj)),
    ("Errors", lambda name, obj, mod: _is_error(obj)),
    ("Triggers", lambda name, obj, mod: mod == "viscobond.engine.triggers"),
    ("Scene, pipeline and time step", lambda name, obj, mod: mod.startswith("viscobond.engine")),
    ("Bond laws", lambda name, obj, mod: mod.startswith("viscobond.systems.bond_laws")),
    ("Contact laws", lambda name, obj, mod: mod == "viscobond.systems.contact_laws"),
    ("Systems", lambda name, obj, mod: mod.startswith("viscobond.systems")),
    ("Toolkit, imported on first use", lambda name, obj, mod: True),
)


def _is_error(obj):
    return inspect.isclass(obj) and issubclass(obj, Exception)


def _target(vb, name):
    """(role, dotted target, module) of ``vb.<name>``."""
    if name in vb._LAZY:
        module, attribute = vb._LAZY[name]
        if attribute is None:
            return "mod", module, module
        return "func", f"{module}.{attribute}", module
    obj = getattr(vb, name)
    if not hasattr(obj, "__qualname__"):      # an instance: the trigger ``always``
        module = type(obj).__module__
        return "data", f"{module}.{name}", module
    role = "class" if inspect.isclass(obj) else "func"
    return role, f"{obj.__module__}.{obj.__qualname__}", obj.__module__


class NamespaceDirective(Directive):
    has_content = False

    def run(self):
        import viscobond as vb

        groups = {title: [] for title, _ in GROUPS}
        for name in vb.__all__:
            role, target, module = _target(vb, name)
            obj = None if name in vb._LAZY else getattr(vb, name)
            title = next(t for t, test in GROUPS if name not in vb._LAZY and test(name, obj, module)
                         or t == GROUPS[-1][0])
            groups[title].append(f"   * - ``vb.{name}``\n     - :py:{role}:`{target}`")
        lines = []
        for title, rows in groups.items():
            if rows:
                lines += [f".. rubric:: {title}", "", ".. list-table::", "   :widths: 30 70", ""]
                lines += [line for row in rows for line in row.split("\n")] + [""]
        node = nodes.container()
        self.state.nested_parse(StringList(lines, "<namespace>"), self.content_offset, node)
        return node.children


_UNDERLINE = re.compile(r"^\s*([-=~^])\1{2,}\s*$")


def heading_rubrics(app, what, name, obj, options, lines):
    """Turn ``Title`` / ``-----`` pairs left in a docstring (after napoleon)
    into ``.. rubric:: Title``."""
    for k in range(len(lines) - 1):
        title, under = lines[k], lines[k + 1]
        if (title.strip() and _UNDERLINE.match(under)
                and len(under.strip()) >= len(title.strip()) - 1
                and not _UNDERLINE.match(title)):
            indent = title[:len(title) - len(title.lstrip())]
            lines[k] = f"{indent}.. rubric:: {title.strip()}"
            lines[k + 1] = ""


_LITERAL = re.compile(r"``.*?``")


def _escape_bars(text):
    """``|`` as ``\\|`` outside inline literals of one line."""
    out, last = [], 0
    for m in _LITERAL.finditer(text):
        out.append(text[last:m.start()].replace("|", "\\|"))
        out.append(m.group(0))
        last = m.end()
    out.append(text[last:].replace("|", "\\|"))
    return "".join(out)


def _indent(line):
    return len(line) - len(line.lstrip())


#: The docstrings cite the project's working notes, which users do not have:
#: (pattern, text in prose, text in literal blocks), in order.
NOTES = (
    (re.compile(r"\(?shared/seed/maxwell_bond_model\.md\)?"), "(MUSEN's model sheet)",
     "(MUSEN's model sheet)"),
    (re.compile(r"\bSPEC\.md's"), "the model's", "the model's"),
    (re.compile(r"\bSPEC\.md\b"), ":doc:`the model </model/maxwell>`", "the model"),
    (re.compile(r"\bSPEC's"), "the model's", "the model's"),
    (re.compile(r"\bSPEC\b"), "the model", "the model"),
    (re.compile(r"\bREFERENCE\.md's"), "the reference solutions'", "the reference solutions'"),
    (re.compile(r"\bREFERENCE\.md\b"), ":doc:`the reference solutions </model/reference>`",
     "the reference solutions"),
)


def _notes(text, prose, begins=False):
    """``text`` with the working notes replaced by the pages that state them;
    ``begins``: a sentence begins with the line."""
    for pattern, in_prose, in_literal in NOTES:
        replacement = in_prose if prose else in_literal

        def sub(m, replacement=replacement):
            start = m.string[:m.start()].rstrip()
            if start.endswith((".", "!", "?")) or not start and begins:
                return replacement[0].upper() + replacement[1:]
            return replacement

        text = pattern.sub(sub, text)
    return text


def inline_text(app, what, name, obj, options, lines):
    """The docstrings write norms and absolute values as ``|x|``, which reST
    reads as a substitution reference: escape every ``|`` outside literal
    blocks (after ``::``), doctest blocks and inline literals. And replace
    the citations of the working notes (:data:`NOTES`)."""
    literal_from = None      # indentation of the paragraph that opened a literal block
    doctest = False
    for k, line in enumerate(lines):
        stripped = line.strip()
        above = lines[k - 1].strip() if k else ""
        begins = not above or above.endswith((".", "!", "?", "::"))
        if literal_from is not None:
            if not stripped or _indent(line) > literal_from:
                lines[k] = _notes(line, False, begins)
                continue
            literal_from = None
        if doctest:
            if stripped:
                continue
            doctest = False
        if stripped.startswith(">>>"):
            doctest = True
            continue
        if "|" in line:
            line = _escape_bars(line)
        lines[k] = _notes(line, True, begins)
        if stripped.endswith("::"):
            literal_from = _indent(line)


_EXEMPT = re.compile(r"^\s*([*+-]\s|\d+[.)]\s|#[.)]\s|:|\.\.\s|>>>|\|\s)")


def _literal_runs(lines):
    """Where the docstrings lay out a run of lines by hand (parameter lists
    with hanging indents, displayed formulas in a block quote), reST reads
    unexpected indentation: make such a run a literal block. A run (lines
    between blank lines, outside literal and doctest blocks) is hand laid
    out when its indentation changes in any way but the one reST allows, a
    first line followed by lines indented alike (a definition list item);
    runs that start a list, a field, a directive or a doctest are left alone."""
    out, k, literal_from = [], 0, None
    while k < len(lines):
        line = lines[k]
        if not line.strip():
            out.append(line)
            k += 1
            continue
        if literal_from is not None and _indent(line) > literal_from:
            out.append(line)
            k += 1
            continue
        literal_from = None
        end = k
        while end < len(lines) and lines[end].strip():
            end += 1
        run = lines[k:end]
        depths = [_indent(r) for r in run]
        regular = len(set(depths)) == 1 or (len(set(depths[1:])) == 1 and depths[1] > depths[0])
        if regular or _EXEMPT.match(run[0]) or min(depths) < depths[0]:
            out += run
            if run[-1].rstrip().endswith("::"):
                literal_from = depths[0]
        else:
            pad = " " * depths[0]
            out += [pad + "::", ""] + ["    " + r for r in run]
            if end < len(lines):
                out.append("")
        k = end
    return out


def hand_layout(app, what, name, obj, options, lines):
    """:func:`_literal_runs` on a docstring, in place."""
    lines[:] = _literal_runs(lines)


def setup(app):
    app.add_directive("schema", SchemaDirective)
    app.add_directive("namespace", NamespaceDirective)
    # after napoleon (priority 500), which turns the sections it knows into fields
    app.connect("autodoc-process-docstring", heading_rubrics, priority=600)
    app.connect("autodoc-process-docstring", hand_layout, priority=601)
    app.connect("autodoc-process-docstring", inline_text, priority=602)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
