"""The one way tetwear writes a picture: matplotlib on its Agg backend (no display needed), a PNG
written atomically (temporary file in the same folder, then a rename: a reader or a killed run never
sees half a picture), the figure closed afterwards so long sweeps do not accumulate them."""
from __future__ import annotations

import io
import os
from pathlib import Path

from tetwear.fsutil import temp_path_for


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use: `import tetwear` stays cheap)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def png_bytes(fig, dpi: int = 130, tight: bool = False) -> bytes:
    """The figure as PNG bytes, for a caller that writes them with its other outputs; closes it."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi, **({"bbox_inches": "tight"} if tight else {}))
    finally:
        pyplot().close(fig)
    return buf.getvalue()


def save_png(fig, path, dpi: int = 130, tight: bool = False) -> Path:
    """Writes the figure to path as PNG, atomically; closes it. Returns the path."""
    path = Path(path)
    tmp = temp_path_for(path)
    try:
        fig.savefig(tmp, format="png", dpi=dpi, **({"bbox_inches": "tight"} if tight else {}))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        pyplot().close(fig)
    return path
