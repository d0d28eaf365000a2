"""Numbers as text: CSV cells, and how the tables have always printed them."""
import csv
import math


def num(cell):
    """A CSV cell as a number; an empty or absent cell is 0, as awk took it."""
    if cell is None or cell.strip() == "":
        return 0.0
    return float(cell)


def shortest(x):
    """The shortest %g text that reads back as x (0.01, 5e-05, 20.96): what a scene file or a
    %.6g column held before it was parsed."""
    if isinstance(x, int):
        return str(x)
    for p in range(1, 18):
        s = "%.*g" % (p, x)
        if float(s) == x:
            return s
    return repr(x)


def fixed5(x):
    """x as the binary's summary prints a headline number ({:.5}); the fig2.csv columns of
    the run's numbers have this form, which the archived sweeps in data/ share."""
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return "%.5f" % x


def fixed5_err(x):
    """A standard error in the same form; '?' where the binary has none."""
    return fixed5(x) if math.isfinite(x) else "?"


def wall1(seconds):
    """Wall seconds to 0.1 s, as table2.csv and fig2.csv have kept them."""
    return "%.1f" % seconds


def read_csv(path):
    """(header, rows as dicts) of a CSV; a row shorter than the header lacks the last keys."""
    with open(path, newline="") as fh:
        r = csv.reader(fh)
        header = next(r)
        rows = []
        for cells in r:
            if not cells:
                continue
            if len(cells) > len(header):
                raise ValueError(f"{path}: a row has {len(cells)} cells, the header {len(header)}")
            rows.append(dict(zip(header, cells)))
    return header, rows


def csv_line(cells):
    """Cells joined by commas; none of ours needs quoting, so none may contain a comma."""
    for c in cells:
        if "," in c or '"' in c or "\n" in c:
            raise ValueError(f"CSV cell {c!r} would need quoting")
    return ",".join(cells)
