"""Sphinx configuration of the stokes-bem documentation.

Build: ``sphinx-build -W --keep-going -b html docs docs/_build/html`` (the gallery's
examples are not run); ``sphinx-build -D plot_gallery=1 -b html docs docs/_build/html``
runs them and puts their pictures beside their code.
"""
from __future__ import annotations

import re
import sys
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version
from pathlib import Path

from sphinx.ext.napoleon.docstring import GoogleDocstring

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the source tree first: its bem, cli, meshes, validation
sys.path.insert(0, str(DOCS / "_ext"))

project = "stokes-bem"
author = "The stokes-bem authors"
copyright = "2026, The stokes-bem authors"
try:
    release = _version("stokes-bem")
except PackageNotFoundError:
    release = "0.1.0"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx_gallery.gen_gallery",
    "bem_docs",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_templates", "**/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip",
                    "auto_examples/*.md5", "auto_examples/*.json"]
templates_path = ["_templates"]

# A broken cross-reference is an error (with -W).  Names of other packages cannot be resolved
# offline (no intersphinx inventories), nor Python's builtins: those alone are let through.
nitpicky = True
_EXTERNAL = r"(numpy|np|scipy|trimesh|meshio|pandas|pd|pyvista|pv|distributed|dask|numba|matplotlib|h5py|psutil|tqdm|threadpoolctl|os|pathlib|typing|collections|concurrent|multiprocessing|argparse|signal|contextlib|functools|tempfile|types|enum|dataclasses|tomllib|io|abc)(\..*)?"
_BUILTIN = r"(int|float|complex|bool|str|bytes|dict|list|tuple|set|frozenset|object|type|None|callable|Callable|Any|Iterable|Iterator|Sequence|Mapping|Path|PathLike|ndarray|array|array_like|optional|default|ValueError|TypeError|RuntimeError|Warning|UserWarning|Exception|KeyboardInterrupt|NamedTuple|Enum|Generator|Literal|Union|Optional|ClassVar|Self|functools\..*|array-like)"
# Private names (a leading underscore) have no page: a docstring may name them for the reader.
_PRIVATE = r"(.*\.)?_\w+"
nitpick_ignore_regex = [(r"py:.*", _EXTERNAL), (r"py:.*", _BUILTIN), (r"py:.*", _PRIVATE)]

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_preserve_defaults = True
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_param = False  # types as text: "(N, 3) float" is a shape, not a cross-reference
napoleon_custom_sections = [("Attributes", "params_style")]

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

html_theme = "pydata_sphinx_theme"
html_title = "stokes-bem"
html_theme_options = {"show_toc_level": 2, "navigation_with_keys": False}
html_static_path: list[str] = []

# The gallery: examples/*.py, run only when plot_gallery is on (-D plot_gallery=1).
sphinx_gallery_conf = {
    "examples_dirs": str(DOCS.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "plot_gallery": "False",
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "remove_config_comments": True,
    "image_scrapers": ("matplotlib",),
}

# The package's docstrings list their fields numpydoc-style under Parameters / Returns /
# Attributes headers, or, in short docstrings, as bare "name : text" lines after the summary.
# Napoleon reads the first; the bare lines are rendered as a list of fields here, before napoleon
# runs, so that both read alike on the page.
_FIELD = re.compile(r"^(?P<name>[A-Za-z_*][\w.*]*(?:, ?[A-Za-z_*][\w.*]*)*) : (?P<text>.*)$")
_HEADER = re.compile(r"^-{3,}$")
_LITERAL_THEN_WORD = re.compile(r"``([^`]+)``(?=\w)")


def _attribute_as_written(self: GoogleDocstring) -> list[str]:
    """A constant's or attribute's docstring as written: napoleon would read a first line
    "Relative margin of the tests: ..." as "type: description" (a convention the package does
    not use; its types are annotations)."""
    return self._consume_to_end()


GoogleDocstring._parse_attribute_docstring = _attribute_as_written


def _bare_fields(app, what, name, obj, options, lines):
    """``autodoc-process-docstring``: bare ``name : text`` lines (and their indented continuation)
    before the first section header become ``* **name** : text`` items; a closing ````literal````
    followed by a letter (````ValueError````s) gets the escaped space reStructuredText needs."""
    out, in_field, sections = [], False, False
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and _HEADER.match(lines[i + 1].strip()) and line.strip():
            sections = True
        line = _LITERAL_THEN_WORD.sub(r"``\1``\\ ", line)
        match = None if sections else _FIELD.match(line)
        if match:
            if out and out[-1].strip() and not in_field:
                out.append("")
            out.append(f"* **{match['name']}** : {match['text']}")
            in_field = True
        elif in_field and line.startswith(" ") and line.strip():
            out.append("  " + line.strip())
        else:
            if in_field and line.strip():
                out.append("")
            in_field = False
            out.append(line)
    lines[:] = out


def _unique_suffix(app, env, node, contnode):
    """Resolve a Python reference written without its module (``:class:`MeshError``` in
    bem.mesh_io, defined in bem.geometry) when exactly one documented object ends with that name;
    anything else stays a broken reference (an error with -W)."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    if not all(part.isidentifier() for part in target.split(".")):
        return None
    domain = env.get_domain("py")
    found = [name for name in domain.objects if name == target or name.endswith("." + target)]
    if not found and "." in target:  # a class's field listed in its docstring: the class itself
        owner = target.rsplit(".", 1)[0]
        found = [name for name in domain.objects if name == owner or name.endswith("." + owner)]
    if len(found) != 1:
        return None
    return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], found[0], node, contnode)


def setup(app):
    app.connect("autodoc-process-docstring", _bare_fields, priority=400)  # before napoleon (500)
    app.connect("missing-reference", _unique_suffix)
