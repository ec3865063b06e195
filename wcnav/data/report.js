/* report.html: the table of every run — sort (click a header), filter, page. No network. */
(function () {
  "use strict";
  var blob = document.getElementById("runs-data");
  if (!blob) { return; }
  var D = JSON.parse(blob.textContent);
  var cols = D.cols, size = D.page || 100;
  var table = document.getElementById("runs");
  var thead = table.tHead, tbody = table.tBodies[0];
  var filterBox = document.getElementById("filter"), statusBox = document.getElementById("status");
  var countEl = document.getElementById("count"), pagerEl = document.getElementById("pager");
  var idx = {};
  cols.forEach(function (c, i) { idx[c.k] = i; idx[c.label] = i; });
  var rank = { failed: 0, error: 1, passed: 2 };
  // JSON has no infinity: numeric columns carry it as "inf" / "-inf"
  D.rows.forEach(function (row) {
    cols.forEach(function (c, i) {
      if (c.num && (row[i] === "inf" || row[i] === "-inf")) { row[i] = row[i] === "inf" ? Infinity : -Infinity; }
    });
  });
  var all = D.rows.map(function (v, i) { return { v: v, i: i, text: v.join(" ").toLowerCase() }; });
  // failures first: failed, then errors, then passed, each in suite order
  all.sort(function (a, b) {
    return (rank[a.v[idx.status]] - rank[b.v[idx.status]]) || (a.i - b.i);
  });
  var view = all, sortCol = -1, sortDir = 1, page = 0;

  function esc(s) {
    return String(s).replace(/[&<>"]/g, function (ch) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[ch];
    });
  }
  function fmt(v) {
    if (v === null || v === undefined) { return "–"; }
    if (typeof v === "number") {
      if (!isFinite(v)) { return v > 0 ? "∞" : "−∞"; }
      return Number.isInteger(v) ? String(v) : String(Number(v.toPrecision(4)));
    }
    if (typeof v === "boolean") { return v ? "yes" : "no"; }
    return esc(v);
  }
  function cmp(a, b, num) {
    if (a === b) { return 0; }
    if (num && typeof a === "number" && typeof b === "number") { return a < b ? -1 : 1; }
    if (typeof a === "boolean") { a = a ? 1 : 0; b = b ? 1 : 0; return a - b; }
    return String(a).localeCompare(String(b), undefined, { numeric: true });
  }

  function header() {
    thead.innerHTML = "<tr>" + cols.map(function (c, i) {
      var mark = i === sortCol ? (sortDir > 0 ? " ▲" : " ▼") : "";
      return '<th data-col="' + i + '" title="' + esc(c.title || c.k) + ' — click to sort"' +
        (c.num ? ' class="num"' : "") + ">" + esc(c.label) + mark + "</th>";
    }).join("") + "</tr>";
  }

  function matcher(q) {
    q = q.trim();
    if (!q) { return null; }
    var m = /^([\w.:]+)\s*(<=|>=|!=|<|>|=)\s*(.+)$/.exec(q);
    if (m && idx[m[1]] !== undefined) {
      var i = idx[m[1]], op = m[2], raw = m[3].trim(), x = Number(raw), isNum = raw !== "" && !isNaN(x);
      return function (r) {
        var v = r.v[i];
        if (v === null || v === undefined) { return false; }
        var a = isNum && typeof v === "number" ? v : String(v), b = isNum && typeof v === "number" ? x : raw;
        switch (op) {
          case "<": return a < b; case ">": return a > b; case "<=": return a <= b;
          case ">=": return a >= b; case "!=": return a != b; default: return a == b;  // eslint-disable-line eqeqeq
        }
      };
    }
    var words = q.toLowerCase().split(/\s+/);
    return function (r) { return words.every(function (w) { return r.text.indexOf(w) >= 0; }); };
  }

  function apply() {
    var f = matcher(filterBox.value), st = statusBox.value;
    view = all.filter(function (r) { return (!st || r.v[idx.status] === st) && (!f || f(r)); });
    if (sortCol >= 0) {
      var num = !!cols[sortCol].num;
      view = view.slice().sort(function (a, b) {
        var x = a.v[sortCol], y = b.v[sortCol], xn = x === null || x === undefined, yn = y === null || y === undefined;
        if (xn || yn) { return (xn - yn) || (a.i - b.i); }          // missing values last, either way
        return sortDir * cmp(x, y, num) || (a.i - b.i);
      });
    }
    page = 0;
    render();
  }

  function render() {
    var pages = Math.max(1, Math.ceil(view.length / size));
    page = Math.min(page, pages - 1);
    var part = view.slice(page * size, (page + 1) * size);
    var html = [];
    for (var j = 0; j < part.length; j++) {
      var r = part[j], cells = [];
      for (var i = 0; i < cols.length; i++) {
        var v = r.v[i], k = cols[i].k;
        if (k === "run") {
          cells.push('<td><a class="runlink" href="' + esc(D.href[r.i]) + '">' + esc(v) + "</a></td>");
        } else if (k === "status") {
          cells.push('<td><span class="badge ' + esc(v) + '">' + esc(v) + "</span></td>");
        } else {
          cells.push("<td" + (cols[i].num ? ' class="num"' : "") + ">" + fmt(v) + "</td>");
        }
      }
      html.push("<tr>" + cells.join("") + "</tr>");
    }
    tbody.innerHTML = html.join("");
    countEl.textContent = view.length + " of " + all.length + " runs";
    pagerEl.innerHTML = pages > 1 ?
      '<button data-p="-1"' + (page === 0 ? " disabled" : "") + ">◀</button> page " + (page + 1) + " of " + pages +
      ' <button data-p="1"' + (page === pages - 1 ? " disabled" : "") + ">▶</button>" : "";
    header();
  }

  thead.addEventListener("click", function (e) {
    var th = e.target.closest("th");
    if (!th) { return; }
    var c = Number(th.getAttribute("data-col"));
    sortDir = c === sortCol ? -sortDir : 1;
    sortCol = c;
    apply();
  });
  pagerEl.addEventListener("click", function (e) {
    var b = e.target.closest("button");
    if (!b) { return; }
    page += Number(b.getAttribute("data-p"));
    render();
  });
  filterBox.addEventListener("input", apply);
  statusBox.addEventListener("change", apply);
  render();
}());
