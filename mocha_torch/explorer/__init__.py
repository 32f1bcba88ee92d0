"""`mocha-torch explore`: a searched run's Pareto front as one interactive, self-contained HTML page
(docs/explorer.md). `data` reads the run's files, `pictures` renders its designs, `page` writes
the HTML (plotly.js and `script`'s linked views inlined), `serve` serves it on localhost."""

from mocha_torch.explorer.data import NoSearchError, explorer_data
from mocha_torch.explorer.page import build_page
from mocha_torch.explorer.serve import serve

__all__ = ["NoSearchError", "build_page", "explorer_data", "serve"]
