"""Sphinx extension of the stokes-bem docs: the command-line reference from the parsers, and the
check that every public name of ``bem`` has a docstring.

``.. bem-cli::`` (in MyST: a ```` ```{bem-cli} ```` block) renders ``bem --help`` and every
``bem COMMAND --help`` as the parsers of ``cli/`` print them, so the reference says what the
command says, in the same words, and follows every option added to a parser.

``.. bem-fields:: bem.results.SWIM_FIELDS`` renders a table of output fields (name -> unit and
meaning, :class:`bem.results.Field`) as the code defines it, so the page on the output files
lists every field the records hold.
"""
from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import os
import pkgutil
import re
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging

LOGGER = logging.getLogger(__name__)

WIDTH = "96"  # argparse wraps the help to $COLUMNS


def _help(parser: argparse.ArgumentParser) -> str:
    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        return parser.format_help()
    finally:
        if previous is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = previous


class BemCli(Directive):
    """One section per subcommand: its one-line summary, then its ``--help`` verbatim."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from cli.main import build_parser

        parser = build_parser()
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        summaries = {choice.dest: choice.help for choice in sub._choices_actions}
        top = nodes.section(ids=["bem"], names=["bem"])
        top += nodes.title(text="bem")
        self.state.document.note_explicit_target(top, top)
        top += nodes.literal_block(text=_help(parser), language="none")
        found = [top]
        for name, command in sub.choices.items():
            section = nodes.section(ids=[f"bem-{name}"], names=[f"bem-{name}"])
            section += nodes.title(text=f"bem {name}")
            if summaries.get(name):
                section += nodes.paragraph(text=summaries[name])
            section += nodes.literal_block(text=_help(command), language="none")
            self.state.document.note_explicit_target(section, section)  # {ref}`bem-swim` finds it
            found.append(section)
        return found


class BemFields(Directive):
    """A table of the fields of a dict ``name -> Field`` named by its dotted path (the argument)."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        module, _, name = self.arguments[0].rpartition(".")
        fields = getattr(importlib.import_module(module), name)
        table = nodes.table()
        group = nodes.tgroup(cols=3)
        table += group
        for width in (30, 14, 56):
            group += nodes.colspec(colwidth=width)

        def row(*cells: nodes.Node) -> nodes.row:
            line = nodes.row()
            for cell in cells:
                entry = nodes.entry()
                entry += nodes.paragraph("", "", cell)
                line += entry
            return line

        head = nodes.thead()
        head += row(nodes.Text("field"), nodes.Text("unit"), nodes.Text("meaning"))
        body = nodes.tbody()
        for key, field in fields.items():
            body += row(nodes.literal(text=key), nodes.Text(field.unit), nodes.Text(field.meaning))
        group += head
        group += body
        return [table]


# Files of the repository that a docs page includes whole: a link to one, in any included file,
# becomes a link to its page.
INCLUDED = {"validation/ERRATA.md": "/guide/validation.md", "bem/DESIGN.md": "/guide/conventions.md"}
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")


def _links_to_pages(app: Sphinx, relative_path, parent_docname: str, content: list[str]) -> None:
    """``include-read``: in an included repository file, ``[text](../validation/ERRATA.md)`` links
    to the page that includes ERRATA.md."""
    root = Path(app.srcdir).parent
    here = (Path(app.srcdir) / relative_path).resolve().parent

    def page(match: re.Match) -> str:
        target = (here / match[1]).resolve()
        try:
            key = target.relative_to(root).as_posix()
        except ValueError:
            return match[0]
        return f"]({INCLUDED[key]}{match[2] or ''})" if key in INCLUDED else match[0]

    content[0] = LINK.sub(page, content[0])


def public_modules(package: str = "bem") -> list[str]:
    """``package`` and its submodules whose names do not start with an underscore."""
    root = importlib.import_module(package)
    return [package] + sorted(f"{package}.{info.name}" for info in pkgutil.iter_modules(root.__path__)
                              if not info.name.startswith("_"))


def _assigned(tree: ast.Module) -> list[str]:
    """Names a module (or class body) assigns at its top level."""
    names = []
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        names += [t.id for t in targets if isinstance(t, ast.Name)]
    return names


def undocumented(module_name: str) -> list[str]:
    """The public names of a module that have no docstring: its functions and classes (those it
    defines, or those in its ``__all__``), the public methods and properties of those classes,
    and the constants it assigns at its top level (a string literal right after the assignment)."""
    module = importlib.import_module(module_name)
    analyzer = ModuleAnalyzer.for_module(module_name)
    attribute_docs = analyzer.find_attr_docs()
    tree = ast.parse(inspect.getsource(module))
    exported = getattr(module, "__all__", None)
    missing = [] if inspect.getdoc(module) else [module_name]
    for name in _assigned(tree):
        if not name.startswith("_") and (exported is None or name in exported) and ("", name) not in attribute_docs:
            missing.append(f"{module_name}.{name}")
    names = exported if exported is not None else [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name)
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        if exported is None and getattr(obj, "__module__", None) != module_name:
            continue  # imported: documented where it is defined
        if not (obj.__doc__ or "").strip():
            missing.append(f"{module_name}.{name}")
        if inspect.isclass(obj) and obj.__module__.startswith("bem"):
            for member, value in vars(obj).items():
                if member.startswith("_") or not (inspect.isfunction(value) or isinstance(value, (property, classmethod, staticmethod))):
                    continue
                function = value.fget if isinstance(value, property) else getattr(value, "__func__", value)
                if not (function.__doc__ or "").strip():
                    missing.append(f"{obj.__module__}.{obj.__qualname__}.{member}")
    return sorted(set(missing))


def _check_docstrings(app: Sphinx) -> None:
    for module_name in public_modules():
        for name in undocumented(module_name):
            LOGGER.warning("public name without a docstring: %s", name, type="bem", subtype="docstring")


def setup(app: Sphinx) -> dict:
    app.add_directive("bem-cli", BemCli)
    app.add_directive("bem-fields", BemFields)
    app.connect("builder-inited", _check_docstrings)
    app.connect("include-read", _links_to_pages)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
