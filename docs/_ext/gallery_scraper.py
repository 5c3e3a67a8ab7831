"""The gallery's image scraper for the figures pyilc returns."""

from __future__ import annotations


def figures_in_namespace(block, block_vars, gallery_conf) -> str:
    """A sphinx-gallery image scraper for the figures pyilc returns (``RunHistory.plot()``
    makes a matplotlib ``Figure`` without pyplot, which the matplotlib scraper does not see):
    every ``Figure`` the example's code block left in its namespace, once."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst
    shown = block_vars.setdefault("pyilc_figures_shown", set())
    paths = []
    for value in list(block_vars["example_globals"].values()):
        if not isinstance(value, Figure) or id(value) in shown:
            continue
        shown.add(id(value))
        if value.canvas.manager is not None:
            continue  # a pyplot figure: the matplotlib scraper, next, shows it
        path = next(block_vars["image_path_iterator"])
        value.savefig(path, dpi=100)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])
