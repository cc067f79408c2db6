"use strict";
// The run's index: rows are arrays (see cpartnr.view.index.COLUMNS); texts go in as textContent.
(function () {
  const D = JSON.parse(document.getElementById("data").textContent);
  const C = {}; D.columns.forEach((c, i) => { C[c] = i; });
  const PAGE = 200;
  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  const header = el("header", { class: "top" });
  header.appendChild(el("h1", {}, "Run " + D.run));
  header.appendChild(el("div", { class: "sub" }, D.rows.length + " result lines \u00b7 " + D.logged + " episodes with an event log (linked) \u00b7 dataset " + D.split));
  document.body.appendChild(header);

  const bar = el("div", { class: "bar filters" });
  function select(id, label, options) {
    const lab = el("label", {}, label + " ");
    const s = el("select", { id: id });
    for (const [v, text] of options) s.appendChild(el("option", { value: v }, text));
    lab.appendChild(s); bar.appendChild(lab);
    s.addEventListener("change", () => { page = 0; render(); });
    return s;
  }
  const cond = select("f-condition", "condition", [["", "all"], ...D.conditions.map((c, i) => [String(i), c])]);
  const agents = select("f-agents", "agents", [["", "all"], ...D.agents.map((a, i) => [String(i), a])]);
  const success = select("f-success", "outcome", [["", "all"], ["1", "success"], ["0", "failure"]]);
  const cat = select("f-category", "category", [["", "all"], ...D.categories.map((c, i) => [String(i), c])]);
  const logged = select("f-logged", "log", [["", "all"], ["1", "with event log"]]);
  const sort = select("f-sort", "sort by", [["episode", "episode"], ["steps", "sim steps \u2193"], ["gap", "oracle gap \u2193"], ["pc", "% complete \u2191"]]);
  const search = el("input", { id: "f-search", type: "search", placeholder: "episode id" });
  search.addEventListener("input", () => { page = 0; render(); });
  bar.appendChild(search);
  document.body.appendChild(bar);

  const main = el("main");
  const summary = el("div", { class: "summary" });
  const pager = el("div", { class: "pager" });
  const prev = el("button", { type: "button" }, "\u2190 previous");
  const next = el("button", { type: "button" }, "next \u2192");
  const where = el("span");
  pager.appendChild(prev); pager.appendChild(where); pager.appendChild(next);
  const table = el("table", { class: "index" });
  const head = el("tr");
  for (const [text, num] of [["episode", 0], ["condition", 0], ["agents", 0], ["categories", 0], ["outcome", 0], ["% complete", 1], ["sim steps", 1], ["oracle", 1], ["gap", 1], ["messages (failed)", 1], ["view", 0]]) {
    head.appendChild(el("th", num ? { class: "num" } : {}, text));
  }
  const thead = el("thead"); thead.appendChild(head); table.appendChild(thead);
  const tbody = el("tbody"); table.appendChild(tbody);
  main.appendChild(summary); main.appendChild(pager); main.appendChild(table);
  document.body.appendChild(main);
  let page = 0;
  prev.addEventListener("click", () => { page = Math.max(0, page - 1); render(); });
  next.addEventListener("click", () => { page += 1; render(); });

  const EPISODE_ORDER = new Intl.Collator("en", { numeric: true });
  const gap = r => (r[C.oracle] === null ? null : r[C.steps] - r[C.oracle]);
  function filtered() {
    const q = search.value.trim();
    let rows = D.rows.filter(r =>
      (cond.value === "" || r[C.condition] === Number(cond.value)) &&
      (agents.value === "" || r[C.agents] === Number(agents.value)) &&
      (success.value === "" || r[C.success] === Number(success.value)) &&
      (cat.value === "" || (r[C.categories] >> Number(cat.value)) & 1) &&
      (logged.value === "" || r[C.view] !== null) &&
      (q === "" || r[C.episode].includes(q)));
    const key = sort.value;
    const byEpisode = (a, b) => EPISODE_ORDER.compare(a[C.episode], b[C.episode]) || a[C.condition] - b[C.condition] || a[C.agents] - b[C.agents];
    if (key === "episode") rows = rows.slice().sort(byEpisode);
    else if (key === "steps") rows = rows.slice().sort((a, b) => b[C.steps] - a[C.steps]);
    else if (key === "gap") rows = rows.slice().sort((a, b) => (gap(b) ?? -Infinity) - (gap(a) ?? -Infinity));
    else if (key === "pc") rows = rows.slice().sort((a, b) => a[C.pc] - b[C.pc]);
    return rows;
  }
  function render() {
    const rows = filtered();
    const pages = Math.max(1, Math.ceil(rows.length / PAGE));
    page = Math.min(page, pages - 1);
    const ok = rows.filter(r => r[C.success] === 1).length;
    summary.textContent = rows.length + " rows \u00b7 " + (rows.length ? Math.round(100 * ok / rows.length) : 0) + "% success";
    where.textContent = "page " + (page + 1) + " of " + pages;
    while (tbody.firstChild) tbody.removeChild(tbody.firstChild);
    for (const r of rows.slice(page * PAGE, (page + 1) * PAGE)) {
      const tr = el("tr");
      tr.appendChild(el("td", {}, r[C.episode]));
      tr.appendChild(el("td", {}, D.conditions[r[C.condition]]));
      tr.appendChild(el("td", {}, D.agents[r[C.agents]]));
      tr.appendChild(el("td", {}, D.categories.filter((c, i) => (r[C.categories] >> i) & 1).join(", ")));
      const o = el("td"); o.appendChild(el("span", { class: "chip " + (r[C.success] ? "ok" : "fail") }, r[C.success] ? "success" : "failure")); tr.appendChild(o);
      tr.appendChild(el("td", { class: "num" }, Math.round(r[C.pc] * 100)));
      tr.appendChild(el("td", { class: "num" }, r[C.steps]));
      tr.appendChild(el("td", { class: "num" }, r[C.oracle] ?? "\u2013"));
      tr.appendChild(el("td", { class: "num" }, gap(r) === null ? "\u2013" : (gap(r) > 0 ? "+" : "") + gap(r)));
      tr.appendChild(el("td", { class: "num" }, r[C.sent] + " (" + r[C.failed] + ")"));
      const v = el("td");
      if (r[C.view] !== null) {
        v.appendChild(el("a", { href: D.pages[r[C.view]] + "#" + encodeURIComponent(D.conditions[r[C.condition]]) }, "view"));
      } else v.textContent = "\u2013";
      tr.appendChild(v);
      tbody.appendChild(tr);
    }
  }
  render();
})();
