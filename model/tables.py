"""The one printer of error tables: a row per action or predictor, a column per reported millisecond."""
import numpy as np


def render_table(rows, ms, corner="ms", markdown=False, label_width=16, average=False):
    """Text of a table (no trailing newline) of rows {row name: [one value per column]}, or a
    list of (row name, values) pairs where names may repeat, under the column headings `ms`.

    A row name or the corner may be a tuple of several label cells (e.g. iteration and minutes).
    markdown: a GitHub table, values with 3 decimals; otherwise plain text, each label cell
    left-aligned in label_width characters and each value in 7. average: a last row "average"
    of the column means (bold in markdown).
    """
    pairs = list(rows.items() if isinstance(rows, dict) else rows)
    corner_cells = _cells(corner)
    if markdown:
        lines = [_markdown_row(corner_cells + tuple(str(m) for m in ms)),
                 "|" + "---|" * (len(corner_cells) + len(ms))]
        lines += [_markdown_row(_cells(name) + tuple(f"{v:.3f}" for v in values)) for name, values in pairs]
        if average:
            lines.append(_markdown_row(("**average**",) + tuple(f"**{v:.3f}**" for v in _column_means(pairs))))
        return "\n".join(lines)
    lines = [_text_labels(corner_cells, label_width) + "".join(f"{m:>7}" for m in ms)]
    lines += [_text_labels(_cells(name), label_width) + "".join(f"{v:7.3f}" for v in values)
              for name, values in pairs]
    if average:
        lines.append(_text_labels(("average",), label_width) + "".join(f"{v:7.3f}" for v in _column_means(pairs)))
    return "\n".join(lines)


def _cells(label):
    return tuple(label) if isinstance(label, tuple) else (label,)


def _markdown_row(cells):
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _text_labels(cells, width):
    return "".join(f"{c:<{width}}" for c in cells)


def _column_means(pairs):
    return np.mean([values for _, values in pairs], axis=0)
