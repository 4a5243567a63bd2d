"""Sphinx configuration of the documentation site (``pip install -e ".[docs]"``, then, from the repository root,
``sphinx-build -W --keep-going -c docs . site`` as CI does; the site is ``site/README.html``).

The site's source is the repository root, so every page is the Markdown file GitHub shows and
every link written for GitHub (``docs/calibration.md`` from the README, ``../CONTRIBUTING.md``
from ``docs/design.md``) resolves as written: only the root pages below and ``docs/`` are read.
The navigation is ``NAV``: adding a page is one line there.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))  # docs/site_pages.py, the site's own extension

project = "saint-torchrl"
author = "saint-torchrl contributors"
html_title = "saint-torchrl"

# The site's navigation, shown in the sidebar in this order: (caption, pages), each page
# "Title <repository path without .md>". A Markdown file under docs/ that no section names
# fails the build ("document isn't included in any toctree"). The README is the home page.
root_doc = "README"
NAV: dict[str, list[str]] = {
    "Guide": [
        "Getting started <docs/guide/getting_started>",
        "Composing with TorchRL <docs/guide/torchrl>",
        "Gymnasium and SB3 <docs/guide/gymnasium>",
        "Evaluate your own agent <docs/evaluate_your_agent>",
        "The environment <docs/guide/environment>",
        "Safety at speed: surrogate measures <docs/guide/safety>",
        "Safety as a constraint: PPO-Lagrangian <docs/guide/constrained>",
        "Many agents: a gap per vehicle <docs/guide/multi_agent>",
        "Speed <docs/guide/speed>",
    ],
    "Reproducing the paper": [
        "Reproducing the paper <docs/guide/reproduce>",
        "Results <docs/guide/results>",
        "The reproduction report <REPRODUCTION>",
        "What settling claims 1-3 would take <docs/power>",
        "How much the agents adapt <docs/agent_adaptation>",
        "Past one machine: Ray <docs/ray>",
    ],
    "Readings and calibrations": [
        "Overview <docs/guide/readings>",
        "R_TTC's readings <docs/ttc_readings>",
        "The human driver <docs/calibration>",
        "ACC collisions <docs/acc_collisions>",
        "The ACC time gap <docs/time_gap>",
        "R_e's readings <docs/efficiency_readings>",
        "The step length <docs/step_length>",
        "The roundabout <docs/roundabout>",
    ],
    "Development": [
        "Design <docs/design>",
        "Contributing <CONTRIBUTING>",
    ],
    "API reference": [
        "saint_torchrl.environment <docs/guide/api/environment>",
        "saint_torchrl.method <docs/guide/api/method>",
        "saint_torchrl.reproduction <docs/guide/api/reproduction>",
    ],
}
site_nav = NAV
ROOT_PAGES = ["README.md", "REPRODUCTION.md", "CONTRIBUTING.md"]
include_patterns = [*ROOT_PAGES, "docs/**"]
# Every other entry of the root is left unread, its folders not even walked (.venv, .git, the built site).
exclude_patterns = sorted(p.name for p in ROOT.iterdir() if p.name not in {"docs", *ROOT_PAGES})
source_suffix = {".md": "markdown"}

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "site_pages",
]

# MyST: GitHub's heading anchors (#what-settling-claims-1-3-would-take), so a link to a heading
# that a page lacks fails the build like a link to a page the site lacks.
myst_heading_anchors = 6
myst_enable_extensions = ["attrs_inline", "dollarmath"]
suppress_warnings: list[str] = []

# autodoc + napoleon: the Google-style docstrings, the types in the signatures only.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
autodoc_typehints = "signature"
autodoc_member_order = "bysource"
autodoc_class_signature = "mixed"
autodoc_default_options = {"members": True, "show-inheritance": True, "special-members": "__call__"}
autoclass_content = "both"
# the docstrings a class inherits (Gymnasium's, TorchRL's) are theirs to document, not this site's
autodoc_inherit_docstrings = False
# ``double backticks`` are code in the docstrings; a single-backtick span reads as code too
default_role = "literal"
add_module_names = True
# A reference to the package's own API (``:class:`SumoError```, a type in a signature) that
# names nothing documented fails the build; other packages' names stay plain code (their
# inventories would need the network).
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(?!saint_torchrl\b).*"),
    (r"py:.*", r".*\._\w+"),  # private bases and helpers
    (r"py:data", r"saint_torchrl\..*"),  # module constants: the reference shows those with a docstring only
]
# named in signatures, kept out of their modules' __all__
nitpick_ignore = [
    ("py:class", "saint_torchrl.environment.measures.Array"),
    ("py:class", "saint_torchrl.reproduction.results_file.Run"),
    ("py:class", "saint_torchrl.reproduction.safety_at_speed.Comparison"),
]

html_theme = "furo"
html_static_path: list[str] = []
pygments_style = "friendly"
