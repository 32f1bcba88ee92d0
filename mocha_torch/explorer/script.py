"""The page's own script: the linked views, drawn with plotly.js from the inlined data."""

SCRIPT = r"""
(function () {
"use strict";
const D = JSON.parse(document.getElementById("explorer-data").textContent);
const N = D.objectives.length;
const COLORS = {front: "#1f77b4", archive: "#ff7f0e", random: "#7f7f7f"};
const DIM = "#d3d3d3";
const CONFIG = {displaylogo: false, responsive: true};
const state = {visible: {front: true, archive: false, random: false}, dominated: true, selected: null, current: null,
               onlySelected: false};
const $ = (id) => document.getElementById(id);
const fix = (x, k) => (x === null || x === undefined) ? "\u2013" : Number(x).toFixed(k);
const vec = (v) => v ? D.objectives.map((n, i) => n + " " + fix(v[i], 3)).join(", ") : "\u2013";
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}[c]));

function shown() {
  return D.points.filter((p) => state.visible[p.set] && (state.dominated || !p.dominated));
}

function hover(p) {
  return D.sets[p.set].label + " #" + p.index + (p.dominated ? " (dominated)" : "") + "<br>" +
    D.objectives.map((n, i) => n + ": " + fix(p.returns[i], 2)).join("<br>") + "<br>w~: " + vec(p.w_tilde);
}

function scatterTraces(axes) {
  const sel = state.selected, three = axes.length === 3;
  return Object.keys(D.sets).filter((s) => state.visible[s]).map((s) => {
    const pts = shown().filter((p) => p.set === s);
    const big = three ? 12 : 14, mid = three ? 7 : 9, small = three ? 5 : 7;
    const trace = {
      type: three ? "scatter3d" : "scatter", mode: "markers", meta: s, name: D.sets[s].label,
      customdata: pts.map((p) => p.id), hovertext: pts.map(hover), hoverinfo: "text",
      marker: {color: pts.map((p) => (sel && !sel.has(p.id)) ? DIM : COLORS[s]),
               size: pts.map((p) => p.id === state.current ? big : (sel && sel.has(p.id) ? mid : small)),
               symbol: pts.map((p) => p.dominated ? "circle-open" : "circle"), line: {color: "#333", width: 1}},
    };
    ["x", "y", "z"].slice(0, axes.length).forEach((a, k) => { trace[a] = pts.map((p) => p.returns[axes[k]]); });
    return trace;
  });
}

function axisTitle(i) { return {title: {text: D.axis_labels[i], font: {size: 11}}}; }

const SLICES = N === 3 ? [[0, 1], [0, 2], [1, 2]] : [];
function drawScatters() {
  const legend = {orientation: "h", y: -0.08};
  if (N === 3) {
    Plotly.react("front", scatterTraces([0, 1, 2]), {
      uirevision: "keep", margin: {l: 0, r: 0, t: 10, b: 0}, legend: legend,
      scene: {xaxis: axisTitle(0), yaxis: axisTitle(1), zaxis: axisTitle(2)}}, CONFIG);
  } else {
    Plotly.react("front", scatterTraces([0, 1]), {uirevision: "keep", dragmode: "select", legend: legend,
      margin: {t: 10}, xaxis: axisTitle(0), yaxis: axisTitle(1)}, CONFIG);
  }
  SLICES.forEach(([i, j], k) => {
    Plotly.react("slice-" + k, scatterTraces([i, j]), {uirevision: "keep", dragmode: "select", showlegend: false,
      margin: {l: 60, r: 10, t: 10, b: 50}, xaxis: axisTitle(i), yaxis: axisTitle(j)}, CONFIG);
  });
}

let parcoordsPoints = [];
function drawParcoords() {
  const pts = parcoordsPoints = shown(), sel = state.selected;
  const dims = D.links.map((n, l) => ({label: n + " scale", range: [0.5, 2],
                                       values: pts.map((p) => D.designs[p.design].scale[l])}))
    .concat(D.objectives.map((n, i) => ({label: "w~ " + n, range: [0, 1], values: pts.map((p) => p.w_tilde[i])})))
    .concat(D.objectives.map((n, i) => ({label: n + " return", values: pts.map((p) => p.returns[i])})));
  const level = {front: 1, archive: 0.5, random: 0.25};  // each set's colour on the scale below
  const color = pts.map((p) => (sel && !sel.has(p.id)) ? 0 : level[p.set]);
  Plotly.react("parcoords", [{type: "parcoords", dimensions: dims, line: {color: color, cmin: 0, cmax: 1,
    colorscale: [[0, DIM], [0.25, COLORS.random], [0.5, COLORS.archive], [1, COLORS.front]]}}],
    {margin: {l: 60, r: 60, t: 40, b: 20}}, CONFIG);
}

function drawTable() {
  const head = ["set", "#", "w*", "w~"].concat(D.links.map((n) => n + " scale"), D.objectives.map((n) => n));
  $("table-head").innerHTML = "<tr>" + head.map((h) => "<th>" + esc(h) + "</th>").join("") + "</tr>";
  const sel = state.selected;
  const rows = shown().filter((p) => !(state.onlySelected && sel && !sel.has(p.id)));
  $("table-body").innerHTML = rows.map((p) => {
    const cls = [p.id === state.current ? "cur" : "", sel ? (sel.has(p.id) ? "sel" : "dim") : ""].join(" ");
    const cells = [p.set, p.index, vec(p.w_star), vec(p.w_tilde)]
      .concat(D.designs[p.design].scale.map((v) => fix(v, 3)), p.returns.map((v) => fix(v, 2)));
    return '<tr data-id="' + p.id + '" class="' + cls + '">' + cells.map((c) => "<td>" + esc(c) + "</td>").join("") +
      "</tr>";
  }).join("");
  $("selection-count").textContent = sel ? sel.size + " selected" : "no selection (drag a box in a 2-D view or " +
    "brush an axis of the parallel coordinates)";
}

let drawing = false;  // redrawing a view may make plotly emit selection events of its own: not the user's
function quietly(draw) {
  drawing = true;
  try { draw(); } finally { drawing = false; }
}

function select(ids, source) {
  if (drawing) return;
  state.selected = ids || null;
  quietly(() => { drawScatters(); if (source !== "parcoords") drawParcoords(); });
  drawTable();
}

function designTable(design) {
  const d = D.designs[design];
  return "<table class='kv'><tr><th>link</th><th>d</th><th>scale</th><th>length (m)</th></tr>" +
    D.links.map((n, l) => "<tr><td>" + esc(n) + "</td><td>" + fix(d.d[l], 3) + "</td><td class='scale'>" +
      fix(d.scale[l], 3) + "</td><td>" + fix(d.length_m[l], 3) + "</td></tr>").join("") + "</table>" +
    (d.picture ? "<img class='still' alt='the design at its start pose' src='" + d.picture + "'>"
               : "<p class='note' id='picture-note'>" + esc(d.pictured ? D.pictures_note : "No picture: pictures " +
                 "are drawn of the Design Pareto set's and the generalist's designs.") + "</p>") +
    "<p><a id='mjcf-link' download='" + D.robot + "_design_" + design + ".xml' href='" + d.mjcf +
    "'>download the MJCF of this design</a></p>";
}

function constraintTable(p) {
  // each --constraint of the search, its value g (g <= 0: satisfied), as pareto recorded it
  const texts = (D.summary && D.summary.constraints) || [];
  if (!p.constraints.length) return "";
  return "<table class='kv' id='constraints'><tr><th>constraint</th><th>g (\u2264 0 holds)</th></tr>" +
    p.constraints.map((g, i) => "<tr><td>" + esc(texts[i] || "constraint " + i) + "</td><td class='constraint'>" +
      fix(g, 4) + (g <= 0 ? " \u2713" : " \u2717") + "</td></tr>").join("") + "</table>";
}

function showDetail(id) {
  const p = D.points[id];
  state.current = id;
  const trials = D.summary && D.summary.config.trials;
  const sem = p.sem ? null : "standard error: not in the files" + (trials ? " (" + trials + " rollout" +
    (trials > 1 ? "s" : "") + " per evaluation, " + (p.set === "front" ? "fresh ones for the re-evaluation" :
    "as the search saw them") + ")" : "");
  $("detail").innerHTML = "<h3>" + esc(D.sets[p.set].label) + " #" + p.index + (p.dominated ? " (dominated)" : "") +
    "</h3><p>w~ (conditioning trade-off): " + vec(p.w_tilde) + "<br>w* (evaluation trade-off): " +
    (p.w_star ? vec(p.w_star) : "\u2013 (archive points have none)") + "</p>" +
    "<table class='kv'><tr><th>objective</th><th>return</th><th>\u00b1 s.e.</th></tr>" +
    D.objectives.map((n, i) => "<tr><td>" + esc(n) + "</td><td class='return'>" + fix(p.returns[i], 2) +
      "</td><td>" + (p.sem ? fix(p.sem[i], 2) : "\u2013") + "</td></tr>").join("") + "</table>" +
    (sem ? "<p class='note'>" + esc(sem) + "</p>" : "") + constraintTable(p) + designTable(p.design);
  quietly(drawScatters);
  drawTable();
}

function showGeneralist(k) {
  const g = D.generalist.designs[k];
  $("detail").innerHTML = "<h3>" + esc(g.label) + "</h3><p>hypervolume of its fixed-design front: " +
    Number(g.hypervolume).toPrecision(4) + "</p>" + designTable(g.design);
}

function onClick(ev) { if (ev && ev.points && ev.points.length) showDetail(ev.points[0].customdata); }

function summary() {
  const s = D.summary, parts = [D.robot + ", " + D.arch + ", " + (D.env_steps || "?") + " env steps; " +
    D.points.filter((p) => p.set === "front").length + " entries in the Design Pareto set"];
  if (s) {
    for (const [front, label] of [["design_pareto_set", "Design Pareto set"], ["archive_front", "archive front"]]) {
      const m = s.means[front];
      if (!m) continue;
      parts.push(label + " hypervolume: " + Object.entries(m).map(([k, v]) =>
        (k === "nsga3" ? "NSGA-III" : k === "random" ? "random search" : k) + " " +
        Number(v.hypervolume).toPrecision(4)).join(", "));
    }
  }
  parts.push("returns: sums over the episode of the per-step rewards, alive terms included");
  $("summary").textContent = parts.join(" \u00b7 ");
}

function curves() {
  const h = D.history;
  if (!h) { $("curves-note").textContent = "no history.jsonl in the run"; return; }
  Plotly.newPlot("curve-reward", Object.entries(h.reward_per_step).map(([n, v]) =>
    ({type: "scatter", mode: "lines", name: n, x: h.env_steps, y: v})),
    {title: {text: "reward per step (alive terms included)"}, xaxis: {title: {text: "env steps"}},
     margin: {t: 40}}, CONFIG);
  const evals = Object.values(h.eval).filter((e) => e.env_steps.length);
  Plotly.newPlot("curve-hv", evals.map((e) => ({type: "scatter", mode: "lines+markers", name: e.label,
    x: e.env_steps, y: e.hypervolume})), {title: {text: evals.length ? "evaluation fronts: hypervolume" :
    "no evaluation rows (train with --eval-every N)"}, xaxis: {title: {text: "env steps"}}, margin: {t: 40}}, CONFIG);
}

function generalist() {
  const g = D.generalist;
  if (!g) { $("generalist").innerHTML = "<p class='note'>No generalist yet: run <code>mocha-torch generalist " +
    esc(D.run_dir) + "</code> for the generalist's and specialists' fixed-design fronts.</p>"; return; }
  $("generalist").innerHTML = "<p>TuRBO evaluated " + g.evaluated + " designs (" + esc(g.stopped) + "). Click a " +
    "row for its design.</p><table class='grid'><tr><th>design</th><th>hypervolume</th>" +
    D.links.map((n) => "<th>" + esc(n) + " scale</th>").join("") + "</tr>" + g.designs.map((e, k) =>
      "<tr data-gen='" + k + "'><td>" + esc(e.label) + "</td><td>" + Number(e.hypervolume).toPrecision(4) + "</td>" +
      D.designs[e.design].scale.map((v) => "<td>" + fix(v, 3) + "</td>").join("") + "</tr>").join("") +
    "</table>" + g.figures.map((src) => "<img class='figure' alt='fixed-design fronts' src='" + src + "'>").join("");
  $("generalist").addEventListener("click", (ev) => {
    const row = ev.target.closest("tr[data-gen]");
    if (row) showGeneralist(Number(row.dataset.gen));
  });
}

function wire() {
  const toggles = {"show-front": "front", "show-archive": "archive", "show-random": "random"};
  for (const [box, set] of Object.entries(toggles)) {
    $(box).disabled = !D.sets[set];
    $(box).checked = !!state.visible[set] && !!D.sets[set];
    $(box).addEventListener("change", (ev) => { state.visible[set] = ev.target.checked; select(state.selected); });
  }
  $("show-dominated").addEventListener("change", (ev) => {
    state.dominated = ev.target.checked;
    select(state.selected);
  });
  $("only-selected").addEventListener("change", (ev) => { state.onlySelected = ev.target.checked; drawTable(); });
  $("clear").addEventListener("click", () => select(null));
  $("table-body").addEventListener("click", (ev) => {
    const row = ev.target.closest("tr[data-id]");
    if (row) showDetail(Number(row.dataset.id));
  });
  const two = N === 3 ? SLICES.map((_, k) => $("slice-" + k)) : [$("front")];
  two.forEach((gd) => {
    gd.on("plotly_selected", (ev) => { if (ev && ev.points) select(new Set(ev.points.map((p) => p.customdata))); });
    gd.on("plotly_deselect", () => select(null));
  });
  [$("front")].concat(N === 3 ? two : []).forEach((gd) => gd.on("plotly_click", onClick));
  $("parcoords").on("plotly_restyle", () => {
    const dims = $("parcoords").data[0].dimensions;
    let ids = null;
    dims.forEach((dim) => {
      const range = dim.constraintrange;
      if (!range || !range.length) return;
      const ranges = Array.isArray(range[0]) ? range : [range];
      const inside = new Set(parcoordsPoints.filter((p, r) =>
        ranges.some(([lo, hi]) => dim.values[r] >= lo && dim.values[r] <= hi)).map((p) => p.id));
      ids = ids ? new Set([...ids].filter((id) => inside.has(id))) : inside;
    });
    select(ids, "parcoords");
  });
}

if (N === 2) $("slices").style.display = "none";
summary();
drawScatters();
drawParcoords();
drawTable();
curves();
generalist();
wire();
window.explorer = {data: D, state: state, showDetail: showDetail, select: select};
})();
"""
