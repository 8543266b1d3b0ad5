"""The review page of a batch: ``--report-dir DIR`` writes ``DIR/index.html``.

One row per garment (a failed stage with no garment report gets one row of
its own): stage, garment, status, matched and inpainted points, time and, with
``--quality``, the tearing (p99.9 of |log stretch|) and stretch (p99) of our
weights next to the three baselines (closest point, the plain paper method, the
anchored plain method), plus the garment's picture. Every column sorts on a click on its header; a box filters to
failures. The page is one self-contained file (its style and script inline, no
network): its pictures are the PNGs in each stage's folder, linked by paths
relative to the page, so ``DIR`` can be moved or served as it is.
"""

import html
import json
import math
import os

#: Rows whose picture loads at once; later ones load as they scroll into view.
EAGER_PICTURES = 100

_STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#1d1d1f;background:#fafafa}
h1{font-size:1.3em;margin:0 0 .3em}
p.counts span{margin-right:1.2em}
.bar{margin:.8em 0}
table{border-collapse:collapse;background:#fff}
th,td{border-bottom:1px solid #e3e3e6;padding:.35em .6em;text-align:left;vertical-align:middle}
th{position:sticky;top:0;background:#f0f0f3;cursor:pointer;user-select:none;white-space:nowrap;
   vertical-align:bottom}
th[aria-sort=ascending]::after{content:" \\25B2"}th[aria-sort=descending]::after{content:" \\25BC"}
td.num{text-align:right;font-variant-numeric:tabular-nums}
td.err{color:#a1001b;max-width:22em}
tr.failed td{background:#fff1f2}
.status{font-weight:600}.failed .status{color:#a1001b}.bound .status{color:#1a6b2f}
img{height:110px;width:auto;display:block}
"""

_SCRIPT = """
(function(){
  var table=document.getElementById('rows'), body=table.tBodies[0];
  var heads=table.tHead.rows[0].cells;
  function key(row,i){var c=row.cells[i],v=c.getAttribute('data-sort');
    if(v===null)v=c.textContent; var n=parseFloat(v);
    return v===''?[2,'']:(!isNaN(n)&&isFinite(v))?[0,n]:[1,v.toLowerCase()];}
  function cmp(a,b){if(a[0]!==b[0])return a[0]-b[0];return a[1]<b[1]?-1:a[1]>b[1]?1:0;}
  Array.prototype.forEach.call(heads,function(th,i){
    th.addEventListener('click',function(){
      var down=th.getAttribute('aria-sort')==='ascending';
      Array.prototype.forEach.call(heads,function(h){h.removeAttribute('aria-sort');});
      th.setAttribute('aria-sort',down?'descending':'ascending');
      var rows=Array.prototype.slice.call(body.rows);
      rows.forEach(function(r,k){r._k=k;});
      rows.sort(function(a,b){var x=key(a,i),y=key(b,i),c=cmp(x,y);
        if(x[0]===2||y[0]===2)return c||a._k-b._k;  // empty cells last either way
        return (down?-c:c)||a._k-b._k;});
      rows.forEach(function(r){body.appendChild(r);});
    });
  });
  var box=document.getElementById('failures');
  function filter(){Array.prototype.forEach.call(body.rows,function(r){
    r.hidden=box.checked&&!r.classList.contains('failed');});}
  box.addEventListener('change',filter); filter();
})();
"""

#: Quality columns: (header, key in GarmentReport.quality).
_QUALITY = (("tearing", "stretch_p999"), ("stretch", "stretch_p99"))


def _number(value, digits=3):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def _cell(text, sort=None, css=None):
    attrs = f' data-sort="{html.escape(str(sort))}"' if sort is not None else ""
    attrs += f' class="{css}"' if css else ""
    return f"<td{attrs}>{html.escape(str(text))}</td>"


def _titled(text, title):
    """A cell showing ``text`` with ``title`` on hover (the stage's path as given)."""
    return f'<td title="{html.escape(str(title), quote=True)}">{html.escape(str(text))}</td>'


def _quality_cells(quality):
    """Ours / closest point / plain / anchored plain, for each quality column."""
    cells = []
    for _, key in _QUALITY:
        if not quality:
            cells.append(_cell(""))
            continue
        ours = quality.get(key)
        others = [(quality.get(m) or {}).get(key) for m in ("closest_point", "plain", "anchored")]
        text = " / ".join(_number(v) or "–" for v in [ours] + others)
        cells.append(_cell(text, sort=_number(ours), css="num"))
    return cells


def _picture_cell(stage_dir, page_dir, garment, index):
    name = garment.get("picture")
    if not name or not stage_dir:
        return "<td></td>"
    path = os.path.join(stage_dir, name)
    if not os.path.isfile(path):
        return "<td></td>"
    src = html.escape(os.path.relpath(path, page_dir).replace(os.sep, "/"), quote=True)
    lazy = ' loading="lazy"' if index >= EAGER_PICTURES else ""
    return (f'<td><a href="{src}"><img src="{src}" alt="{html.escape(garment["path"])}"'
            f"{lazy}></a></td>")


def _head(text):
    """A header; a quality one breaks after its name (``tearing:`` / the three methods)."""
    name, colon, rest = text.partition(": ")
    return f"{html.escape(name)}<br>{html.escape(rest)}" if colon else html.escape(text)


def _rows(batch, page_dir, with_quality):
    rows = []
    for stage in batch.stages:
        garments = stage.garments or [{"path": "", "status": stage.status, "reason": stage.error}]
        for garment in garments:
            failed = stage.status == "failed" or garment["status"] == "failed"
            status = "up-to-date" if garment.get("freshness") == "up-to-date" else garment["status"]
            reason = garment.get("reason") or (stage.error if failed else "")
            seconds = (garment.get("timings") or {}).get("total")
            # A garment this run did not compute (up to date, skipped) has no counts to show: blank, not 0.
            counted = seconds is not None
            cells = [_titled(stage.relative or stage.stage, stage.stage), _cell(garment["path"]),
                     _cell(status, css="status"),
                     _cell(garment.get("matched", "") if counted else "", css="num"),
                     _cell(garment.get("inpainted", "") if counted else "", css="num"),
                     _cell(_number(seconds), sort=_number(seconds), css="num")]
            if with_quality:
                cells += _quality_cells(garment.get("quality"))
            cells.append(_picture_cell(stage.report_dir, page_dir, garment, len(rows)))
            cells.append(_cell(reason, css="err" if failed else None))
            css = "failed" if failed else html.escape(status)
            rows.append(f'<tr class="{css}">{"".join(cells)}</tr>')
    return rows


def write_review(batch, report_dir):
    """Write ``report_dir/index.html`` for ``batch``.

    Parameters
    ----------
    batch : BatchReport
    report_dir : str

    Returns
    -------
    str
        The page's path.
    """
    page_dir = os.path.abspath(os.fspath(report_dir))
    os.makedirs(page_dir, exist_ok=True)
    with_quality = any(g.get("quality") for s in batch.stages for g in s.garments)
    heads = ["stage", "garment", "status", "matched", "inpainted", "time (s)"]
    heads += [f"{name}: ours / closest / plain / anchored" for name, _ in _QUALITY] if with_quality else []
    heads += ["picture", "reason"]
    counts = batch.counts()
    summary = "".join(f"<span>{html.escape(k)}: <b>{v}</b></span>" for k, v in counts.items())
    page = "\n".join([
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width,initial-scale=1">',
        '<link rel="icon" href="data:,">', "<title>usd_skin_transfer batch review</title>",
        f"<style>{_STYLE}</style></head><body>",
        "<h1>usd_skin_transfer batch review</h1>",
        f'<p class="counts">{len(batch.stages)} stages: {summary}</p>',
        '<div class="bar"><label><input type="checkbox" id="failures"> failures only</label></div>',
        '<table id="rows"><thead><tr>' + "".join(f"<th>{_head(h)}</th>" for h in heads)
        + "</tr></thead><tbody>", *_rows(batch, page_dir, with_quality), "</tbody></table>",
        f'<script type="application/json" id="counts">{json.dumps(counts)}</script>',
        f"<script>{_SCRIPT}</script>", "</body></html>", ""])
    path = os.path.join(page_dir, "index.html")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(page)
    return path
