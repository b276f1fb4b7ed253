// smartrob replay: plays per-step records of one or more runs in synchronised panels.
// Everything is drawn on canvases from the data in the #smartrob-data script tag (the ones drawn
// once are shown as images of them, and the plots' cursors are elements moved over them).
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("smartrob-data").textContent);
  // Okabe–Ito colours.
  const C = {
    blue: "#0072B2", green: "#009E73", orange: "#E69F00", vermilion: "#D55E00", sky: "#56B4E9",
    purple: "#CC79A7", yellow: "#F0E442", black: "#000000", truth: "#B0B0B0", loose: "#7F7F7F",
  };
  const LAYERS = [
    ["truth", "true walls", true, "truth"],
    ["segments", "map segments", true, "blue"],
    ["bands", "(α, r) 3σ bands", false, "purple"],
    ["chains", "chains + open ends", true, "sky"],
    ["points", "scan points", true, "green"],
    ["path", "estimated path", true, "blue"],
    ["truepath", "true path", true, "black"],
    ["odom", "odometry path", false, "purple"],
    ["ellipse", "3σ pose ellipse", true, "black"],
    ["ghosts", "ghost segments", true, "vermilion"],
    ["labels", "line ids", false, "blue"],
    ["obs", "observations", false, "orange"],
    ["movers", "movers", true, "purple"],
    ["particles", "particles", true, "loose"],
    ["goal", "explorer goal", true, "black"],
  ];
  const EVENT_COLOUR = {
    created: "#BBBBBB", merged: C.sky, dropped: C.purple, chain_closed: C.green, ghost_born: C.vermilion,
    association_failure: C.orange, association_recovery: C.blue, mode: C.black,
  };
  const layers = {};
  for (const [k, , on] of LAYERS) layers[k] = on;

  function b64bytes(s) {
    const bin = atob(s);
    const u = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u[i] = bin.charCodeAt(i);
    return u;
  }
  function wrap(a) {
    while (a > Math.PI) a -= 2 * Math.PI;
    while (a <= -Math.PI) a += 2 * Math.PI;
    return a;
  }
  function el(tag, attrs, parent) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) {
      if (k === "text") e.textContent = attrs[k];
      else e.setAttribute(k, attrs[k]);
    }
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v, d) {
    return v === null || v === undefined || !isFinite(v) ? "–" : v.toFixed(d);
  }

  // ---- per-run preparation ----
  const runs = DATA.runs.map(prepare);
  function prepare(R) {
    const u = b64bytes(R.pts);
    R.ptsArr = new Int16Array(u.buffer, 0, u.length >> 1);
    // Chain states from the steps and the snapshots, sorted by step index.
    R.chainStates = R.chains.map((c) => ({ i: c.i, chains: c.chains }));
    for (const s of R.snaps) R.chainStates.push({ i: s.i, chains: s.chains });
    R.chainStates.sort((a, b) => a.i - b.i);
    R.moverAt = new Map(R.movers.map((m) => [m[0], m[1]]));
    R.particleAt = new Map(R.particles.map((p) => [p[0], p[1]]));
    R.corrCache = new Map();
    R.important = R.events.filter((e) => e.kind !== "created");
    return R;
  }
  function latest(list, i) {
    // The last element with .i <= i (list sorted by .i), or null.
    let lo = 0, hi = list.length - 1, best = null;
    while (lo <= hi) {
      const mid = (lo + hi) >> 1;
      if (list[mid].i <= i) { best = list[mid]; lo = mid + 1; } else hi = mid - 1;
    }
    return best;
  }
  // Map lines after step i: [alpha, r, a, b, c, x1, y1, x2, y2, ghost] by id.
  // The last answer is kept: a redraw of the same step reuses it, and playing forward applies
  // only the new steps' changes (the entries are never mutated, so maps can share them).
  function linesAt(R, i) {
    const last = R.linesLast;
    if (last && last.i === i) return last.lines;
    const snap = latest(R.snaps, i);
    let lines = new Map();
    let from = 0;
    if (last && last.i < i && (!snap || snap.i <= last.i)) {
      lines = new Map(last.lines);
      from = last.i + 1;
    } else if (snap) {
      for (const l of snap.lines) lines.set(l[0], l.slice(1));
      from = snap.i + 1;
    }
    R.linesLast = { i, lines };
    for (let k = from; k <= i; k++) {
      for (const c of R.changes[k]) {
        if (c[0] === 2 || c[0] === 3) lines.delete(c[1]);
        else lines.set(c[1], [c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12]]);
      }
    }
    return lines;
  }
  function chainsAt(R, i) {
    const s = latest(R.chainStates, i);
    return s ? s.chains : [];
  }
  // Diverging, colour-blind safe: blue (−100%) – white (0) – vermilion (+100%), Okabe–Ito ends.
  function corrColour(p) {
    const x = Math.max(-100, Math.min(100, p)) / 100;
    const to = x >= 0 ? [213, 94, 0] : [0, 114, 178];
    const f = Math.abs(x);
    return [255 + (to[0] - 255) * f, 255 + (to[1] - 255) * f, 255 + (to[2] - 255) * f];
  }
  function corrAt(R, i) {
    let best = null;
    for (const s of R.snaps) if (s.i <= i && s.corr) best = s; else if (s.i > i) break;
    if (!best) return null;
    if (!R.corrCache.has(best.i)) {
      // The record keeps the lower triangle row by row: (i, j), j <= i, at i(i+1)/2 + j.
      const low = new Int8Array(b64bytes(best.corr.lower).buffer);
      const n = best.corr.ids.length;
      const v = new Int8Array(n * n);
      for (let a = 0, k = 0; a < n; a++) for (let b = 0; b <= a; b++, k++) { v[a * n + b] = low[k]; v[b * n + a] = low[k]; }
      const off = document.createElement("canvas");
      off.width = n; off.height = n;
      const octx = off.getContext("2d");
      const img = octx.createImageData(n, n);
      for (let k = 0; k < n * n; k++) {
        const col = corrColour(v[k]);
        img.data[4 * k] = col[0];
        img.data[4 * k + 1] = col[1];
        img.data[4 * k + 2] = col[2];
        img.data[4 * k + 3] = 255;
      }
      octx.putImageData(img, 0, 0);
      const rows = new Map();
      best.corr.ids.forEach((id, k) => { if (k >= 3 && !rows.has(id)) rows.set(id, k); });
      const entry = { canvas: off, n, ids: best.corr.ids, rows, values: v, step: R.step[best.i] };
      entry.zeroShare = zeroShare(entry);
      R.corrCache.set(best.i, entry);
    }
    return R.corrCache.get(best.i);
  }

  // Share of zero entries off the 2×2 line blocks and the pose block, in percent ("–" without
  // any): near 100% for the simplified filter, which keeps no cross-covariances. Computed once
  // per snapshot (it visits every entry).
  function zeroShare(c) {
    const blk = new Int32Array(c.n);
    for (let k = 0; k < c.n; k++) blk[k] = k < 3 ? -1 : c.rows.get(c.ids[k]);
    let z = 0, all = 0;
    for (let a = 0; a < c.n; a++) for (let b = 0; b < c.n; b++) {
      if (blk[a] === blk[b]) continue;
      all++; if (c.values[a * c.n + b] === 0) z++;
    }
    return all ? (100 * z / all).toFixed(0) : "–";
  }

  // ---- shared state ----
  const steps = Math.max(...runs.map((r) => r.n));
  let step = 0, playing = false, speed = 10, trail = 0, frames = 0, dirty = true, lastTime = null, acc = 0;

  // ---- layout sizes ----
  // Reading clientWidth after a DOM change forces a synchronous layout, which cost more than
  // the drawing itself. Each element's CSS size is read once, then kept by a ResizeObserver
  // (which runs after the browser's own layout, when the read is free).
  const sizes = new Map();
  const resizeObserver = typeof ResizeObserver === "function" ? new ResizeObserver(onResize) : null;
  function cssSize(e) {
    let s = sizes.get(e);
    if (!s) {
      s = [e.clientWidth, e.clientHeight];
      sizes.set(e, s);
      if (resizeObserver) resizeObserver.observe(e);
    }
    return s;
  }
  function onResize(entries) {
    let changed = false;
    for (const en of entries) {
      const e = en.target, old = sizes.get(e), w = e.clientWidth, h = e.clientHeight;
      if (!old || old[0] !== w || old[1] !== h) { sizes.set(e, [w, h]); changed = true; }
    }
    if (changed) invalidate();
  }
  // Drops every cached layer and drawn state, so that the next frame redraws everything.
  function invalidate() {
    for (const P of panels) {
      for (const k in P.plots) P.plots[k].bg = null;
      P.mapBase = null; P.ground = null; P.mapKey = null; P.corrKey = null; P.pathLayers.clear();
    }
    tlWidth = null;
    dirty = true;
  }

  // World bounds over every run: truth, poses, final lines.
  const bounds = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
  function addB(x, y) {
    if (!isFinite(x) || !isFinite(y)) return;
    bounds.x0 = Math.min(bounds.x0, x); bounds.x1 = Math.max(bounds.x1, x);
    bounds.y0 = Math.min(bounds.y0, y); bounds.y1 = Math.max(bounds.y1, y);
  }
  for (const R of runs) {
    for (const e of R.truth_segments || []) { addB(e[0][0], e[0][1]); addB(e[1][0], e[1][1]); }
    for (let i = 0; i < R.n; i++) addB(R.pose[3 * i], R.pose[3 * i + 1]);
    for (const l of linesAt(R, R.n - 1).values()) { addB(l[5], l[6]); addB(l[7], l[8]); }
  }
  if (!isFinite(bounds.x0)) { bounds.x0 = -5; bounds.y0 = -5; bounds.x1 = 5; bounds.y1 = 5; }
  const view = { cx: 0, cy: 0, zoom: 1 };
  function resetView() {
    view.cx = (bounds.x0 + bounds.x1) / 2; view.cy = (bounds.y0 + bounds.y1) / 2; view.zoom = 1; dirty = true;
  }
  resetView();

  // ---- controls ----
  const slider = document.getElementById("slider");
  slider.max = String(steps - 1);
  slider.addEventListener("input", () => seek(+slider.value));
  document.getElementById("play").addEventListener("click", togglePlay);
  document.getElementById("back").addEventListener("click", () => seek(step - 1));
  document.getElementById("fwd").addEventListener("click", () => seek(step + 1));
  document.getElementById("prev-event").addEventListener("click", () => jumpEvent(-1));
  document.getElementById("next-event").addEventListener("click", () => jumpEvent(1));
  const speedSel = document.getElementById("speed");
  speedSel.addEventListener("change", () => { speed = +speedSel.value; });
  const trailSel = document.getElementById("trail");
  trailSel.addEventListener("change", () => { trail = +trailSel.value; dirty = true; });
  document.getElementById("help-btn").addEventListener("click", () => {
    const h = document.getElementById("help"); h.hidden = !h.hidden;
  });
  const layerBox = document.getElementById("layers");
  const anyTruth = runs.some((r) => r.has_truth);
  LAYERS.forEach(([k, label], n) => {
    if (!anyTruth && (k === "truth" || k === "truepath" || k === "ghosts")) { layers[k] = false; return; }
    const lab = el("label", { title: n < 9 ? "key " + (n + 1) : "" }, layerBox);
    const cb = el("input", { type: "checkbox", id: "layer-" + k }, lab);
    cb.checked = layers[k];
    cb.addEventListener("change", () => { layers[k] = cb.checked; dirty = true; });
    lab.appendChild(document.createTextNode(" " + label));
  });
  function setLayer(k, on) {
    layers[k] = !!on;
    const cb = document.getElementById("layer-" + k);
    if (cb) cb.checked = layers[k];
    dirty = true;
  }
  // Legend.
  const legend = document.getElementById("legend");
  const legendItems = [
    [C.blue, "map segment / estimated path"], [C.green, "matched point"], [C.orange, "unmatched point"],
    [C.loose, "point on no segment"], [C.sky, "chain"], [C.yellow, "open end"], [C.purple, "(α, r) band / odometry"],
    [C.black, "robot, 3σ ellipse, true path (dashed), explorer goal (×)"],
  ];
  if (runs.some((r) => r.particles.length)) legendItems.push(["rgba(90,90,90,0.75)", "particle (area ∝ weight)"]);
  if (anyTruth) legendItems.push([C.truth, "true walls"], [C.vermilion, "ghost segment"]);
  for (const [col, label] of legendItems) {
    const it = el("span", { class: "item" }, legend);
    el("span", { class: "sw", style: "background:" + col + (col === C.yellow ? ";outline:1px solid #000" : "") }, it);
    it.appendChild(document.createTextNode(label));
  }

  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT" && e.target.type !== "checkbox" && e.target.type !== "range") return;
    const big = e.shiftKey ? 10 : 1;
    switch (e.key) {
      case " ": togglePlay(); break;
      case "ArrowRight": seek(step + big); break;
      case "ArrowLeft": seek(step - big); break;
      case "PageDown": seek(step + 100); break;
      case "PageUp": seek(step - 100); break;
      case "Home": seek(0); break;
      case "End": seek(steps - 1); break;
      case "n": jumpEvent(1); break;
      case "p": jumpEvent(-1); break;
      case "]": bumpSpeed(1); break;
      case "[": bumpSpeed(-1); break;
      case "?": document.getElementById("help").hidden = !document.getElementById("help").hidden; break;
      default:
        if (/^[1-9]$/.test(e.key)) {
          const k = LAYERS[+e.key - 1][0];
          setLayer(k, !layers[k]);
        } else return;
    }
    e.preventDefault();
  });
  function bumpSpeed(d) {
    const i = Math.max(0, Math.min(speedSel.options.length - 1, speedSel.selectedIndex + d));
    speedSel.selectedIndex = i; speed = +speedSel.value;
  }
  function togglePlay() {
    playing = !playing;
    if (playing && step >= steps - 1) seek(0);
    document.getElementById("play").textContent = playing ? "❚❚ pause" : "▶ play";
    lastTime = null; acc = 0;
    // Pausing draws the parts that playing left behind out of view.
    if (!playing) { writeUrl(); dirty = true; }
  }
  function jumpEvent(dir) {
    let best = null;
    for (const R of runs) {
      for (const e of R.important) {
        if (dir > 0 && e.index > step && (best === null || e.index < best)) best = e.index;
        if (dir < 0 && e.index < step && (best === null || e.index > best)) best = e.index;
      }
    }
    if (best !== null) seek(best);
  }
  function seek(n) {
    n = Math.max(0, Math.min(steps - 1, Math.round(+n || 0)));
    if (n !== step) { step = n; dirty = true; }
    if (slider.value !== String(step)) slider.value = String(step);
    // The URL follows at the end of the task (many seeks in one task write it once); while
    // playing, the loop writes it now and then (Chromium drops history writes past 200 in 10 s).
    if (!playing && !urlPending) { urlPending = true; queueMicrotask(writeUrl); }
    return step;
  }
  let urlStep = null, urlPending = false, urlTime = 0;
  function writeUrl() {
    urlPending = false;
    if (step === urlStep) return;
    urlStep = step; urlTime = performance.now();
    try { history.replaceState(null, "", "#step=" + step); } catch (err) { /* file:// in some browsers */ }
  }
  function fromHash() {
    const m = /step=(\d+)/.exec(location.hash);
    if (m) seek(+m[1]);
  }
  window.addEventListener("hashchange", fromHash);

  // ---- panels ----
  const panelsEl = document.getElementById("panels");
  const tip = el("div", { class: "tip" }, document.body);
  const PLOTS = [
    ["nees", "pose NEES (log) with 95% χ²(3) bounds"],
    ["nis", "mean NIS (log) with 95% χ²(2) bounds"],
    ["ex", "x error [m] with ±3σ"],
    ["ey", "y error [m] with ±3σ"],
    ["ephi", "heading error [°] with ±3σ"],
    ["lines", "map lines"],
    ["share", "share of observations matched"],
  ];
  const panels = runs.map((R, k) => makePanel(R, k));
  function makePanel(R, k) {
    const div = el("section", { class: "panel", id: "panel-" + k }, panelsEl);
    el("h2", { text: R.title }, div);
    const status = el("div", { class: "status" }, div);
    const map = el("canvas", { class: "map", id: "map-" + k }, div);
    const P = { R, k, div, status, map, plots: {}, hover: null, hoverRow: null, pathLayers: new Map() };
    for (const [key, label] of PLOTS) {
      if (!R.has_truth && (key === "nees" || key[0] === "e")) continue;
      el("h3", { text: label }, div);
      // The cursor and its value are elements over the plot's canvas, moved by a transform: the
      // canvas itself is drawn once, so playing neither repaints nor re-uploads it.
      const box = el("div", { class: "plotbox" }, div);
      const canvas = el("canvas", { class: "plot" }, box);
      const img = el("img", { class: "plot", alt: label, style: "display:none" }, box);
      const cur = el("div", { class: "cursor" }, box);
      const val = el("span", { class: "cursor-value" }, box);
      P.plots[key] = { box, canvas, img, cur, val, bg: null, w: 0, vx: null };
    }
    const lower = el("div", { class: "lower" }, div);
    P.lower = lower;
    const cb = el("div", { class: "corrbox" }, lower);
    P.corrTitle = el("h3", { text: "correlation of the state" }, cb);
    P.corr = el("canvas", { class: "corr", width: 600, height: 600 }, cb);
    P.corrLegend = el("canvas", { class: "corrlegend", width: 600, height: 64 }, cb);
    drawCorrLegend(P.corrLegend);
    showAsImage(P.corrLegend, el("img", { class: "corrlegend", alt: "colour scale", style: "display:none" }, cb));
    P.corrNote = el("div", { style: "font-size:14px;max-width:300px" }, cb);
    const as = el("div", { class: "assoc" }, lower);
    el("h3", { text: "association at this step" }, as);
    P.assoc = el("div", {}, as);
    el("h3", { text: "events" }, div);
    P.events = el("div", { class: "events" }, div);
    // Map interaction: hover, zoom, pan.
    let drag = null;
    map.addEventListener("mousedown", (e) => { drag = { x: e.clientX, y: e.clientY, cx: view.cx, cy: view.cy }; });
    window.addEventListener("mouseup", () => { drag = null; });
    map.addEventListener("mousemove", (e) => {
      if (drag) {
        const s = P.scale / (window.devicePixelRatio || 1);
        view.cx = drag.cx - (e.clientX - drag.x) / s; view.cy = drag.cy + (e.clientY - drag.y) / s; dirty = true;
        return;
      }
      const w = toWorld(P, e);
      let best = null, bd = 10 / (P.scale / (window.devicePixelRatio || 1));
      for (const [id, l] of P.lines || []) {
        const d = segDist(w[0], w[1], l[5], l[6], l[7], l[8]);
        if (d < bd) { bd = d; best = id; }
      }
      if (best !== P.hover) { P.hover = best; dirty = true; }
      if (best !== null) {
        const l = P.lines.get(best);
        showTip(e, "line " + best + ": α = " + (l[0] * 180 / Math.PI).toFixed(2) + "°, r = " + l[1].toFixed(3) +
          " m, σα = " + (Math.sqrt(Math.max(0, l[2])) * 180 / Math.PI).toFixed(3) + "°, σr = " +
          (100 * Math.sqrt(Math.max(0, l[4]))).toFixed(2) + " cm" + (l[9] ? " — ghost" : ""));
      } else hideTip();
    });
    map.addEventListener("mouseleave", () => { hideTip(); if (P.hover !== null) { P.hover = null; dirty = true; } });
    map.addEventListener("wheel", (e) => {
      e.preventDefault();
      const w = toWorld(P, e);
      const f = Math.exp(-e.deltaY * 0.0015);
      view.zoom = Math.max(0.2, Math.min(200, view.zoom * f));
      view.cx = w[0] - (w[0] - view.cx) / f; view.cy = w[1] - (w[1] - view.cy) / f;
      dirty = true;
    }, { passive: false });
    map.addEventListener("dblclick", resetView);
    P.corr.addEventListener("mousemove", (e) => {
      const c = P.corrData;
      if (!c) return;
      const r = P.corr.getBoundingClientRect();
      const row = Math.floor((e.clientY - r.top) / r.height * c.n);
      const col = Math.floor((e.clientX - r.left) / r.width * c.n);
      if (row < 0 || row >= c.n || col < 0 || col >= c.n) return;
      const name = (k) => (k < 3 ? c.ids[k] : "line " + c.ids[k] + ((k - c.rows.get(c.ids[k])) ? " r" : " α"));
      showTip(e, name(row) + " × " + name(col) + ": " + c.values[row * c.n + col] + "%");
      const id = row >= 3 ? c.ids[row] : null;
      if (id !== P.hover) { P.hover = id; dirty = true; }
    });
    P.corr.addEventListener("mouseleave", () => { hideTip(); P.hover = null; dirty = true; });
    return P;
  }
  function showTip(e, text) {
    tip.textContent = text; tip.style.display = "block";
    tip.style.left = (e.clientX + 14) + "px"; tip.style.top = (e.clientY + 14) + "px";
  }
  function hideTip() { tip.style.display = "none"; }
  function segDist(px, py, x1, y1, x2, y2) {
    const dx = x2 - x1, dy = y2 - y1, l2 = dx * dx + dy * dy;
    let t = l2 > 0 ? ((px - x1) * dx + (py - y1) * dy) / l2 : 0;
    t = Math.max(0, Math.min(1, t));
    return Math.hypot(px - x1 - t * dx, py - y1 - t * dy);
  }
  function toWorld(P, e) {
    const r = P.map.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const x = (e.clientX - r.left) * dpr, y = (e.clientY - r.top) * dpr;
    return [view.cx + (x - P.map.width / 2) / P.scale, view.cy - (y - P.map.height / 2) / P.scale];
  }

  // ---- plots ----
  // Series of a run for a plot: {v: values (null = none), lo, hi: envelope, bounds: [a, b], log}.
  function series(R, key) {
    const n = R.n, v = new Array(n), lo = new Array(n), hi = new Array(n);
    let env = false, log = false, bnd = null;
    for (let i = 0; i < n; i++) {
      const tx = R.truth ? R.truth[3 * i] : 0, ty = R.truth ? R.truth[3 * i + 1] : 0, tp = R.truth ? R.truth[3 * i + 2] : 0;
      switch (key) {
        case "nees": v[i] = R.nees[i]; break;
        case "nis": v[i] = R.nis[i]; break;
        case "ex": v[i] = R.pose[3 * i] - tx; lo[i] = -3 * R.sd[3 * i]; hi[i] = 3 * R.sd[3 * i]; env = true; break;
        case "ey": v[i] = R.pose[3 * i + 1] - ty; lo[i] = -3 * R.sd[3 * i + 1]; hi[i] = 3 * R.sd[3 * i + 1]; env = true; break;
        case "ephi": v[i] = wrap(R.pose[3 * i + 2] - tp) * 180 / Math.PI; lo[i] = -3 * R.sd[3 * i + 2] * 180 / Math.PI; hi[i] = -lo[i]; env = true; break;
        case "lines": v[i] = R.lines[i]; break;
        case "share": v[i] = R.share[i]; break;
      }
    }
    if (key === "nees") { log = true; bnd = R.nees_bounds; }
    if (key === "nis") { log = true; bnd = R.nis_bounds; }
    return { v, lo: env ? lo : null, hi: env ? hi : null, bounds: bnd, log };
  }
  // Shared y ranges across runs, so that side-by-side plots compare.
  const ranges = {};
  for (const [key] of PLOTS) {
    let a = Infinity, b = -Infinity;
    for (const R of runs) {
      if (!R.has_truth && (key === "nees" || key[0] === "e")) continue;
      const s = series(R, key);
      for (let i = 0; i < R.n; i++) {
        for (const x of [s.v[i], s.lo && s.lo[i], s.hi && s.hi[i]]) {
          if (x === null || x === undefined || !isFinite(x)) continue;
          const y = s.log ? Math.log10(Math.max(x, 1e-3)) : x;
          a = Math.min(a, y); b = Math.max(b, y);
        }
      }
      if (s.bounds) { a = Math.min(a, Math.log10(s.bounds[0])); b = Math.max(b, Math.log10(s.bounds[1])); }
    }
    if (!isFinite(a)) { a = 0; b = 1; }
    if (key === "share") { a = 0; b = 1; }
    if (key === "lines") a = 0;
    if (key[0] === "e") { const m = Math.max(Math.abs(a), Math.abs(b)); a = -m; b = m; }
    if (b - a < 1e-9) b = a + 1;
    ranges[key] = [a, b];
  }
  // The static part of a plot (frame, bounds, envelope, the whole curve), drawn once per width
  // and shown as an image; the cursor moves over it.
  function drawPlotBg(P, key) {
    const pl = P.plots[key], cv = pl.canvas, R = P.R, dpr = window.devicePixelRatio || 1;
    const [cw, ch] = cssSize(pl.box), w = Math.round(cw * dpr), h = Math.round(ch * dpr);
    cv.width = w; cv.height = h; // also clears it
    const g = opaque(cv);
    const s = series(R, key), [a, b] = ranges[key], L = 54 * dpr, T = 4 * dpr, B = h - 4 * dpr;
    const X = (i) => L + (w - L - 4 * dpr) * (steps > 1 ? i / (steps - 1) : 0);
    const Y = (y) => B - (B - T) * ((s.log ? Math.log10(Math.max(y, 1e-3)) : y) - a) / (b - a);
    g.fillStyle = "#fff"; g.fillRect(0, 0, w, h);
    g.strokeStyle = "#999"; g.lineWidth = dpr; g.strokeRect(L, T, w - L - 4 * dpr, B - T);
    g.fillStyle = "#222"; g.font = (13 * dpr) + "px DejaVu Sans, Arial, sans-serif"; g.textAlign = "right";
    const lab = (y) => (s.log ? (y >= 100 ? Math.pow(10, y).toExponential(0) : Math.pow(10, y).toPrecision(2)) : (Math.abs(y) >= 100 ? y.toFixed(0) : y.toPrecision(2)));
    g.fillText(lab(b), L - 4 * dpr, T + 12 * dpr); g.fillText(lab(a), L - 4 * dpr, B);
    if (s.lo) {
      g.fillStyle = "rgba(204,121,167,0.35)"; g.beginPath();
      for (let i = 0; i < R.n; i++) g.lineTo(X(i), Y(s.hi[i]));
      for (let i = R.n - 1; i >= 0; i--) g.lineTo(X(i), Y(s.lo[i]));
      g.closePath(); g.fill();
      g.strokeStyle = "#888"; g.beginPath(); g.moveTo(L, Y(0)); g.lineTo(w, Y(0)); g.stroke();
    }
    if (s.bounds) {
      g.strokeStyle = C.vermilion; g.setLineDash([6 * dpr, 4 * dpr]); g.lineWidth = 1.5 * dpr;
      for (const y of s.bounds) { g.beginPath(); g.moveTo(L, Y(y)); g.lineTo(w, Y(y)); g.stroke(); }
      g.setLineDash([]);
    }
    g.strokeStyle = C.blue; g.lineWidth = 1.5 * dpr; g.beginPath();
    let pen = false;
    for (let i = 0; i < R.n; i++) {
      const y = s.v[i];
      if (y === null || y === undefined || !isFinite(y)) { pen = false; continue; }
      if (pen) g.lineTo(X(i), Y(y)); else { g.moveTo(X(i), Y(y)); pen = true; }
    }
    g.stroke();
    if (s.bounds) {
      // Share of steps inside the band, written in the corner.
      let inside = 0, all = 0;
      for (const y of s.v) if (y !== null && isFinite(y)) { all++; if (y >= s.bounds[0] && y <= s.bounds[1]) inside++; }
      g.textAlign = "left"; g.fillStyle = "#222";
      g.fillText(all ? (100 * inside / all).toFixed(0) + "% of steps inside" : "no value", L + 6 * dpr, T + 13 * dpr);
    }
    showAsImage(cv, pl.img);
    pl.bg = true; pl.w = w; pl.X = X; pl.s = s; pl.dpr = dpr;
    pl.i = null; pl.x = null; pl.vx = null; pl.text = null; pl.right = null;
  }
  // The cursor at step i: a 2 px line over the whole plot and the value beside it, in bold
  // (on the right of the line, or on its left in the last 30% of the plot).
  function drawPlot(P, key, i) {
    const pl = P.plots[key], dpr = window.devicePixelRatio || 1;
    if (!pl.bg || pl.w !== Math.round(cssSize(pl.box)[0] * dpr)) drawPlotBg(P, key);
    if (pl.i === i) return;
    pl.i = i;
    const x = pl.X(i) / pl.dpr, v = pl.s.v[i];
    const text = v === null || v === undefined ? "–" : (Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3));
    const right = pl.X(i) > pl.w * 0.7;
    if (x !== pl.x) { pl.x = x; pl.cur.style.transform = "translateX(" + x + "px)"; }
    if (text !== pl.text) { pl.text = text; pl.val.textContent = text; }
    if (x !== pl.vx || right !== pl.right) {
      pl.vx = x; pl.right = right;
      pl.val.style.transform = right ? "translateX(" + (x - 5) + "px) translateX(-100%)" : "translateX(" + (x + 5) + "px)";
    }
  }
  // Shows canvas `cv`, once drawn, as the image `img` of it (the canvas is then hidden but kept,
  // with its pixels): the compositor copies every canvas on the page again on every frame,
  // changed or not, but rasters an image once. Until the image has loaded the canvas shows.
  function showAsImage(cv, img) {
    const gen = (img.gen || 0) + 1;
    img.gen = gen;
    cv.toBlob((blob) => {
      if (!blob || img.gen !== gen) return;
      const url = URL.createObjectURL(blob);
      img.onload = () => {
        if (img.url) URL.revokeObjectURL(img.url);
        img.url = url;
        if (img.gen === gen) { img.style.display = ""; cv.style.display = "none"; }
      };
      img.src = url;
    });
  }
  // The 2-D context of a canvas drawn opaque all over: the compositor then copies it without
  // blending and skips what lies under it.
  function opaque(cv) {
    return cv.getContext("2d", { alpha: false });
  }

  // ---- map ----
  // The map's static layer for the present view: the white ground and the true walls, drawn
  // once to an offscreen canvas and copied under every frame.
  function mapBase(P, w, h, s, dpr) {
    const R = P.R, key = [w, h, s, view.cx, view.cy, layers.truth].join(" ");
    if (P.mapBase && P.mapBase.key === key) return P.mapBase.canvas;
    const cv = document.createElement("canvas"); cv.width = w; cv.height = h;
    const g = opaque(cv);
    g.fillStyle = "#fff"; g.fillRect(0, 0, w, h);
    if (layers.truth && R.truth_segments) {
      g.setTransform(s, 0, 0, -s, w / 2 - s * view.cx, h / 2 + s * view.cy);
      g.lineCap = "round";
      g.strokeStyle = C.truth; g.lineWidth = 5 * dpr / s;
      for (const e of R.truth_segments) { g.beginPath(); g.moveTo(e[0][0], e[0][1]); g.lineTo(e[1][0], e[1][1]); g.stroke(); }
      g.fillStyle = C.truth;
      for (const c of R.truth_circles || []) { g.beginPath(); g.arc(c[0], c[1], c[2], 0, 2 * Math.PI); g.fill(); }
    }
    P.mapBase = { key, canvas: cv };
    return cv;
  }
  // The paths from step 0 (trail "whole run") are drawn in stretches of PATH_CHUNK steps: the
  // whole stretches are kept on a transparent offscreen canvas per panel and path, which grows
  // while playing forward; only the last, partial stretch is stroked every frame. Stroking a
  // run's thousand poses every frame was a good part of the map's cost. The stretches start at
  // fixed steps, so a step looks the same however it was reached; their dashes continue by
  // lineDashOffset, and only their joins (every PATH_CHUNK-th pose) may differ from one
  // polyline's by less than a pixel.
  const PATH_CHUNK = 32;
  const pathLengths = new WeakMap();
  // Length of the path `arr` from pose 0 to pose k, in metres, by k.
  function pathLength(arr) {
    let cum = pathLengths.get(arr);
    if (!cum) {
      const n = arr.length / 3;
      cum = new Float64Array(Math.max(1, n));
      for (let k = 1; k < n; k++) {
        const d = Math.hypot(arr[3 * k] - arr[3 * k - 3], arr[3 * k + 1] - arr[3 * k - 2]);
        cum[k] = cum[k - 1] + (isFinite(d) ? d : 0);
      }
      pathLengths.set(arr, cum);
    }
    return cum;
  }
  // Strokes `arr` from pose a to pose b on g (in world coordinates); `phased`: its dashes in
  // phase with a stroke from pose 0 (else they start at pose a).
  function strokeStretch(g, arr, a, b, width, dash, col, px, phased) {
    g.strokeStyle = col; g.lineWidth = px(width); g.setLineDash(dash.map(px));
    g.lineDashOffset = phased && dash.length ? pathLength(arr)[a] : 0;
    g.beginPath(); g.moveTo(arr[3 * a], arr[3 * a + 1]);
    for (let k = a + 1; k <= b; k++) g.lineTo(arr[3 * k], arr[3 * k + 1]);
    g.stroke(); g.setLineDash([]); g.lineDashOffset = 0;
  }
  // The offscreen canvas holding the stretches of `arr` up to pose m (a multiple of PATH_CHUNK).
  function pathLayer(P, arr, col, dash, width, m, w, h, s, dpr) {
    const key = [w, h, s, dpr, view.cx, view.cy].join(" ");
    let L = P.pathLayers.get(arr);
    if (!L || L.key !== key || L.upTo > m) {
      const cv = L && L.canvas.width === w && L.canvas.height === h ? L.canvas : document.createElement("canvas");
      cv.width = w; cv.height = h; // also clears it
      L = { key, canvas: cv, upTo: 0 };
      P.pathLayers.set(arr, L);
    }
    if (L.upTo < m) {
      const g = L.canvas.getContext("2d");
      g.setTransform(s, 0, 0, -s, w / 2 - s * view.cx, h / 2 + s * view.cy);
      g.lineCap = "round";
      const px = (n) => n * dpr / s;
      for (; L.upTo < m; L.upTo += PATH_CHUNK) strokeStretch(g, arr, L.upTo, L.upTo + PATH_CHUNK, width, dash, col, px, true);
    }
    return L.canvas;
  }
  // What the map draws first at step i: the static layer and, with the trail "whole run", the
  // paths' whole stretches up to step i, composed once per stretch (PATH_CHUNK steps) and copied
  // as one opaque picture every frame. The last, partial stretches go over it, over every
  // path's whole stretches (drawn in turn, a path's partial stretch would lie under the later
  // paths' whole ones: they differ only where a path crosses another's older part).
  const PATHS = [["odom", "odom", C.purple, [2, 3], 1.5], ["truepath", "truth", C.black, [6, 4], 1.5], ["path", "pose", C.blue, [], 2]];
  function mapGround(P, i, w, h, s, dpr) {
    const base = mapBase(P, w, h, s, dpr);
    if (trail !== 0) return base;
    const R = P.R, m = Math.floor(i / PATH_CHUNK) * PATH_CHUNK;
    const on = PATHS.filter(([k, arr]) => layers[k] && R[arr]);
    const key = [P.mapBase.key, dpr, m, on.map(([k]) => k).join()].join(" ");
    let G = P.ground;
    if (G && G.key === key) return G.canvas;
    const cv = G && G.canvas.width === w && G.canvas.height === h ? G.canvas : document.createElement("canvas");
    cv.width = w; cv.height = h;
    const g = opaque(cv);
    g.drawImage(base, 0, 0);
    for (const [, arr, col, dash, width] of on) g.drawImage(pathLayer(P, R[arr], col, dash, width, m, w, h, s, dpr), 0, 0);
    P.ground = { key, canvas: cv };
    return cv;
  }
  function drawMap(P, i) {
    const R = P.R, cv = P.map, dpr = window.devicePixelRatio || 1;
    const [cw, ch] = cssSize(cv), w = Math.round(cw * dpr), h = Math.round(ch * dpr);
    if (cv.width !== w || cv.height !== h) { cv.width = w; cv.height = h; P.mapKey = null; }
    const fit = Math.min(w / (bounds.x1 - bounds.x0 + 2), h / (bounds.y1 - bounds.y0 + 2));
    const s = fit * view.zoom;
    P.scale = s;
    // Everything the picture depends on besides the data of step i: unchanged, no redraw (the
    // other panel's run may have ended, or only the heat map's hover moved).
    const key = [i, P.hover, trail, w, h, view.cx, view.cy, view.zoom, LAYERS.map(([k]) => +layers[k]).join("")].join(" ");
    if (P.mapKey === key) return;
    P.mapKey = key;
    const g = opaque(cv);
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.drawImage(mapGround(P, i, w, h, s, dpr), 0, 0);
    g.setTransform(s, 0, 0, -s, w / 2 - s * view.cx, h / 2 + s * view.cy);
    const px = (n) => n * dpr / s;
    const lines = linesAt(R, i);
    P.lines = lines;
    const line = (x1, y1, x2, y2) => { g.beginPath(); g.moveTo(x1, y1); g.lineTo(x2, y2); g.stroke(); };
    g.lineCap = "round";
    const x = R.pose[3 * i], y = R.pose[3 * i + 1], phi = R.pose[3 * i + 2];
    // The paths (with the trail "whole run", only their last, partial stretch: the ground holds
    // the rest).
    const from = trail > 0 ? Math.max(0, i - trail) : Math.floor(i / PATH_CHUNK) * PATH_CHUNK;
    for (const [k, arr, col, dash, width] of PATHS) if (layers[k] && R[arr]) strokeStretch(g, R[arr], from, i, width, dash, col, px, trail === 0);
    P.bandFactor = 1;
    if (layers.bands) {
      // A map line's 3σ is often millimetres: widen every band by the factor (1, 2, 5, 10, …)
      // that makes the median one at least 6 px wide on each side; the map says by how much.
      P.bandFactor = bandFactor(lines, s / dpr);
      g.fillStyle = "rgba(204,121,167,0.5)";
      for (const l of lines.values()) band(g, l, P.bandFactor);
    }
    if (P.hover !== null && lines.has(P.hover)) {
      const l = lines.get(P.hover);
      g.strokeStyle = C.yellow; g.lineWidth = px(14); line(l[5], l[6], l[7], l[8]);
    }
    if (layers.segments) {
      g.strokeStyle = C.blue; g.lineWidth = px(3);
      for (const l of lines.values()) line(l[5], l[6], l[7], l[8]);
    }
    if (layers.ghosts) {
      g.strokeStyle = C.vermilion; g.lineWidth = px(6);
      for (const l of lines.values()) if (l[9]) line(l[5], l[6], l[7], l[8]);
    }
    if (layers.chains) {
      g.strokeStyle = C.sky; g.lineWidth = px(2.5); g.setLineDash([px(5), px(4)]);
      const chains = chainsAt(R, i);
      for (const c of chains) {
        const ids = c.lines, m = ids.length - (c.closed ? 0 : 1);
        for (let k = 0; k < m; k++) {
          const a = lines.get(ids[k]), b = lines.get(ids[(k + 1) % ids.length]);
          if (!a || !b || ids[k] === ids[(k + 1) % ids.length]) continue;
          let best = null;
          for (const p of [[a[5], a[6]], [a[7], a[8]]]) for (const q of [[b[5], b[6]], [b[7], b[8]]]) {
            const d = Math.hypot(p[0] - q[0], p[1] - q[1]);
            if (!best || d < best[2]) best = [p, q, d];
          }
          line(best[0][0], best[0][1], best[1][0], best[1][1]);
        }
      }
      g.setLineDash([]);
      g.fillStyle = C.yellow; g.strokeStyle = C.black; g.lineWidth = px(1.5);
      for (const c of chains) for (const e of c.open_ends) { g.beginPath(); g.arc(e[0], e[1], px(6), 0, 2 * Math.PI); g.fill(); g.stroke(); }
    }
    const cs = Math.cos(phi), sn = Math.sin(phi);
    if (layers.points) {
      const a = R.pts_at[i], b = R.pts_at[i + 1], P3 = R.ptsArr, r = px(2.2);
      for (const [cls, col] of [[0, C.loose], [1, C.orange], [2, C.green]]) {
        g.fillStyle = col; g.beginPath();
        for (let k = a; k < b; k++) {
          if (P3[3 * k + 2] !== cls) continue;
          const u = P3[3 * k] / 100, v = P3[3 * k + 1] / 100;
          g.rect(x + cs * u - sn * v - r, y + sn * u + cs * v - r, 2 * r, 2 * r);
        }
        g.fill();
      }
    }
    if (layers.obs) {
      g.lineWidth = px(4);
      for (const o of R.obs[i]) {
        g.strokeStyle = o[4] ? C.green : C.orange;
        line(x + cs * o[0] - sn * o[1], y + sn * o[0] + cs * o[1], x + cs * o[2] - sn * o[3], y + sn * o[2] + cs * o[3]);
      }
    }
    if (layers.movers && R.moverAt.has(i)) {
      g.fillStyle = "rgba(204,121,167,0.8)";
      for (const m of R.moverAt.get(i)) { g.beginPath(); g.arc(m[0], m[1], m[2], 0, 2 * Math.PI); g.fill(); }
    }
    if (layers.particles && R.particleAt.has(i)) {
      // Dots with an area in proportion to the weight (equal weights: 3 px across).
      const cloud = R.particleAt.get(i), m = cloud.length;
      g.fillStyle = "rgba(90,90,90,0.75)";
      for (const p of cloud) {
        const d = px(Math.min(9, 3 * Math.sqrt(Math.max(0, p[3]) * m)));
        if (d <= 0) continue;
        g.beginPath(); g.arc(p[0], p[1], d / 2, 0, 2 * Math.PI); g.fill();
      }
    }
    const goal = R.goal ? R.goal[i] : null;
    if (layers.goal && goal) {
      // The explorer's goal: a dashed line from the robot and a cross in a ring.
      g.strokeStyle = C.black; g.lineWidth = px(1.5); g.setLineDash([px(4), px(4)]);
      line(x, y, goal[0], goal[1]); g.setLineDash([]);
      g.lineWidth = px(3); const k = px(8);
      line(goal[0] - k, goal[1] - k, goal[0] + k, goal[1] + k); line(goal[0] - k, goal[1] + k, goal[0] + k, goal[1] - k);
      g.beginPath(); g.arc(goal[0], goal[1], px(11), 0, 2 * Math.PI); g.stroke();
    }
    if (layers.ellipse) {
      const [A, Bm, ang] = [R.ell[3 * i], R.ell[3 * i + 1], R.ell[3 * i + 2]];
      g.strokeStyle = C.black; g.lineWidth = px(2); g.beginPath();
      // The ellipse in the map frame: major semi-axis A along angle ang.
      for (let k = 0; k <= 48; k++) {
        const t = 2 * Math.PI * k / 48, u = A * Math.cos(t), v = Bm * Math.sin(t);
        const ex = x + Math.cos(ang) * u - Math.sin(ang) * v, ey = y + Math.sin(ang) * u + Math.cos(ang) * v;
        if (k === 0) g.moveTo(ex, ey); else g.lineTo(ex, ey);
      }
      g.stroke();
    }
    // Robot: 0.35 m × 0.60 m body and a heading arrow.
    const at = (u, v) => [x + cs * u - sn * v, y + sn * u + cs * v];
    g.fillStyle = "rgba(255,255,255,0.7)"; g.strokeStyle = C.black; g.lineWidth = px(2);
    g.beginPath(); for (const p of [at(0.175, 0.3), at(-0.175, 0.3), at(-0.175, -0.3), at(0.175, -0.3)]) g.lineTo(p[0], p[1]);
    g.closePath(); g.fill(); g.stroke();
    g.fillStyle = C.black; g.beginPath(); for (const p of [at(0.45, 0), at(0.2, 0.12), at(0.2, -0.12)]) g.lineTo(p[0], p[1]);
    g.closePath(); g.fill();
    // Labels and the scale bar in screen coordinates.
    g.setTransform(1, 0, 0, 1, 0, 0);
    const scr = (wx, wy) => [w / 2 + s * (wx - view.cx), h / 2 - s * (wy - view.cy)];
    if (layers.labels) {
      g.font = "bold " + (15 * dpr) + "px DejaVu Sans, Arial, sans-serif"; g.textAlign = "center"; g.textBaseline = "middle";
      g.lineWidth = 3 * dpr; g.strokeStyle = "#fff"; g.fillStyle = C.blue;
      for (const [id, l] of lines) {
        const p = scr((l[5] + l[7]) / 2 - 0.25 * Math.cos(l[0]), (l[6] + l[8]) / 2 - 0.25 * Math.sin(l[0]));
        g.strokeText(String(id), p[0], p[1]); g.fillText(String(id), p[0], p[1]);
      }
      g.textBaseline = "alphabetic";
    }
    const target = w * 0.2 / s;
    const len = [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100].reverse().find((l) => l <= target) || 0.1;
    g.fillStyle = C.black; g.fillRect(12 * dpr, h - 18 * dpr, len * s, 5 * dpr);
    g.font = (14 * dpr) + "px DejaVu Sans, Arial, sans-serif"; g.textAlign = "left";
    g.fillText(len < 1 ? (len * 100).toFixed(0) + " cm" : len + " m", 12 * dpr, h - 24 * dpr);
    if (layers.bands && P.bandFactor > 1) {
      g.fillStyle = C.purple; g.font = "bold " + (14 * dpr) + "px DejaVu Sans, Arial, sans-serif";
      g.fillText("(α, r) 3σ bands drawn " + P.bandFactor + "× wider", 12 * dpr + len * s + 16 * dpr, h - 13 * dpr);
    }
  }
  // σ of a line's position along its normal at (px, py): σ² = σrr − 2sσαr + s²σαα at the
  // coordinate s along (−sin α, cos α).
  function lineSigma(l, px, py) {
    const [al, , a, b, c] = l;
    const s = -Math.sin(al) * px + Math.cos(al) * py;
    return Math.sqrt(Math.max(0, c - 2 * s * b + s * s * a));
  }
  function bandFactor(lines, pxPerM) {
    const w = [];
    for (const l of lines.values()) {
      const h = 3 * Math.max(lineSigma(l, l[5], l[6]), lineSigma(l, l[7], l[8]));
      if (h > 0 && isFinite(h)) w.push(h);
    }
    if (!w.length || !(pxPerM > 0)) return 1;
    w.sort((a, b) => a - b);
    const med = w[w.length >> 1] * pxPerM;
    for (let d = 1; d <= 1e6; d *= 10) for (const f of [1, 2, 5]) if (med * f * d >= 6 || f * d >= 1e6) return f * d;
    return 1e6;
  }
  // The 3σ band of a line, widened by `factor`.
  function band(g, l, factor) {
    const [al, , , , , x1, y1, x2, y2] = l;
    const nx = Math.cos(al), ny = Math.sin(al), N = 8;
    const off = (px, py) => 3 * factor * lineSigma(l, px, py);
    g.beginPath();
    for (let k = 0; k <= N; k++) {
      const px = x1 + (x2 - x1) * k / N, py = y1 + (y2 - y1) * k / N, d = off(px, py);
      g.lineTo(px + d * nx, py + d * ny);
    }
    for (let k = N; k >= 0; k--) {
      const px = x1 + (x2 - x1) * k / N, py = y1 + (y2 - y1) * k / N, d = off(px, py);
      g.lineTo(px - d * nx, py - d * ny);
    }
    g.closePath(); g.fill();
  }

  // The heat map's legend: the palette from −100% to +100% with ticks.
  function drawCorrLegend(cv) {
    // Drawn at twice its CSS size, as the heat map.
    const g = cv.getContext("2d"), W = cv.width, L = 36, R = W - 36;
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, cv.height);
    for (let x = L; x < R; x++) {
      const c = corrColour(-100 + 200 * (x - L) / (R - L - 1));
      g.fillStyle = "rgb(" + c.map(Math.round).join(",") + ")"; g.fillRect(x, 2, 1, 24);
    }
    g.strokeStyle = "#444"; g.lineWidth = 2; g.strokeRect(L - 1, 1, R - L + 2, 26);
    g.fillStyle = "#222"; g.font = "26px DejaVu Sans, Arial, sans-serif"; g.textAlign = "center";
    for (const p of [-100, -50, 0, 50, 100]) {
      const x = L + (R - L - 1) * (p + 100) / 200;
      g.fillRect(x - 1, 27, 2, 8);
      g.fillText((p > 0 ? "+" : p < 0 ? "−" : "") + Math.abs(p) + "%", x, 60);
    }
  }
  function drawCorr(P, i) {
    const c = corrAt(P.R, i);
    P.corrData = c;
    // The heat map changes only with its snapshot and the hovered wall's rows.
    const key = c ? c.step + " " + (P.hover !== null && c.rows.has(P.hover) ? P.hover : "") : "none";
    if (P.corrKey === key) return;
    P.corrKey = key;
    const g = P.corr.getContext("2d"), W = P.corr.width;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, W);
    if (!c) {
      setText(P.corrNote, P.R.snaps.some((s) => s.corr)
        ? "no snapshot with a correlation matrix yet at this step"
        : "this record holds no correlation matrix (its filter did not write one)");
      return;
    }
    g.imageSmoothingEnabled = false;
    g.drawImage(c.canvas, 0, 0, W, W);
    const cell = W / c.n;
    // Pose rows / line blocks separator.
    g.strokeStyle = "#000"; g.lineWidth = 1;
    g.strokeRect(0, 0, 3 * cell, 3 * cell);
    if (P.hover !== null && c.rows.has(P.hover)) {
      const r = c.rows.get(P.hover);
      g.strokeStyle = C.black; g.lineWidth = 3;
      g.strokeRect(0, r * cell, W, 2 * cell); g.strokeRect(r * cell, 0, 2 * cell, W);
    }
    setText(P.corrNote, "snapshot of step " + c.step + ": " + ((c.n - 3) / 2) + " lines; " + c.zeroShare +
      "% of the off-block entries are zero (blank). Rows and columns: x, y, φ, then (α, r) per line in id order; hover a wall to mark its rows.");
  }
  // Sets an element's text only when it changes: an unchanged write would still dirty the layout.
  function setText(e, text) {
    if (e.textContent !== text) e.textContent = text;
  }
  // The table belongs to the step: its rows are kept and only their cells' text and colour
  // rewritten when the step changes (building the table anew cost a parse and a layout).
  function drawAssoc(P, i) {
    if (P.assocStep === i) return;
    P.assocStep = i;
    if (!P.assocTable) {
      P.assocTable = el("table", {}, P.assoc);
      const head = el("tr", {}, P.assocTable);
      for (const t of ["obs", "outcome", "line", "NIS", "gated candidates (line: NIS)"]) el("th", { text: t }, head);
      P.assocRows = [];
      P.assocNone = el("tr", {});
      el("td", { colspan: 5, text: "no observation" }, P.assocNone);
    }
    const rows = P.R.assoc[i], pool = P.assocRows;
    while (pool.length < rows.length) {
      const tr = el("tr", {}), td = [];
      for (let k = 0; k < 5; k++) td.push(el("td", {}, tr));
      td[1].style.fontWeight = "bold";
      pool.push({ tr, td, colour: null });
    }
    rows.forEach((a, k) => {
      const r = pool[k];
      if (!r.tr.parentNode) P.assocTable.insertBefore(r.tr, P.assocNone.parentNode ? P.assocNone : null);
      const col = a[3] === "matched" ? C.green : a[3] === "new" ? C.blue : C.orange;
      if (r.colour !== col) { r.colour = col; r.td[1].style.color = col; }
      setText(r.td[0], String(a[0]));
      setText(r.td[1], a[3] + (a[4] ? " (" + String(a[4]).replace(/_/g, " ") + ")" : ""));
      setText(r.td[2], a[1] === null ? "–" : String(a[1]));
      setText(r.td[3], fmt(a[2], 2));
      setText(r.td[4], a[5].map((c) => c[0] + ": " + fmt(c[1], 2)).join(", "));
    });
    for (let k = rows.length; k < pool.length && pool[k].tr.parentNode; k++) pool[k].tr.remove();
    if (!rows.length && !P.assocNone.parentNode) P.assocTable.appendChild(P.assocNone);
    if (rows.length && P.assocNone.parentNode) P.assocNone.remove();
  }
  // The events list shows the 4 important events up to step i and the 4 after it: rebuilt
  // only when that window moves; the event of step i (if any) is marked in place.
  function drawEvents(P, i) {
    const ev = P.R.important;
    let k = 0;
    while (k < ev.length && ev[k].index <= i) k++;
    if (P.eventsK !== k) {
      P.eventsK = k;
      P.eventItems = [];
      P.events.innerHTML = "";
      for (const e of ev.slice(Math.max(0, k - 4), k + 4)) {
        const d = el("div", { class: "" }, P.events);
        const a = el("a", { text: "step " + P.R.step[e.index] }, d);
        a.addEventListener("click", () => seek(e.index));
        d.appendChild(document.createTextNode(" — " + e.text));
        d.style.borderLeft = "6px solid " + EVENT_COLOUR[e.kind]; d.style.paddingLeft = "4px";
        P.eventItems.push({ index: e.index, div: d, now: false });
      }
      if (!P.eventItems.length) P.events.textContent = "no events";
    }
    for (const it of P.eventItems) {
      const now = it.index === i;
      if (it.now !== now) { it.now = now; it.div.className = now ? "now" : ""; }
    }
  }
  function drawStatus(P, i) {
    const R = P.R;
    const sd = (k) => R.sd[3 * i + k];
    const matched = R.obs[i].filter((o) => o[4]).length;
    const mode = R.modes[R.mode[i]];
    setText(P.status, "step " + R.step[i] + (i < step ? " (run ended)" : "") + " · t = " + R.t[i].toFixed(1) + " s · " +
      R.lines[i] + " lines · matched " + matched + "/" + R.obs[i].length +
      (mode ? " · " + mode.replace(/_/g, " ") : "") +
      (R.has_truth ? " · NEES " + fmt(R.nees[i], 2) : "") + " · σ x " + (100 * sd(0)).toFixed(1) + " cm, y " +
      (100 * sd(1)).toFixed(1) + " cm, φ " + (sd(2) * 180 / Math.PI).toFixed(2) + "°");
  }
  const timeline = document.getElementById("timeline");
  // The timeline's events are drawn once per width and shown as an image; the cursor is an
  // element over them, moved by a transform.
  const tlBox = document.createElement("div");
  tlBox.className = "plotbox timeline";
  tlBox.title = timeline.title;
  timeline.parentNode.insertBefore(tlBox, timeline);
  tlBox.appendChild(timeline);
  const tlImg = el("img", { alt: "events", style: "display:none" }, tlBox);
  const tlCursor = el("div", { class: "cursor" }, tlBox);
  tlBox.addEventListener("click", (e) => {
    const r = tlBox.getBoundingClientRect();
    const i = Math.round((e.clientX - r.left) / r.width * (steps - 1));
    let best = i, bd = 6 / r.width * (steps - 1);
    for (const R of runs) for (const ev of R.important) {
      if (Math.abs(ev.index - i) < bd) { bd = Math.abs(ev.index - i); best = ev.index; }
    }
    seek(best);
  });
  let tlWidth = null, tlX = null;
  function drawTimeline() {
    const dpr = window.devicePixelRatio || 1, [cw, ch] = cssSize(tlBox);
    const w = Math.round(cw * dpr), h = Math.round(ch * dpr);
    if (tlWidth !== w) {
      tlWidth = w;
      timeline.width = w; timeline.height = h;
      const g = opaque(timeline);
      g.fillStyle = "#fff"; g.fillRect(0, 0, w, h);
      const band = h / runs.length;
      runs.forEach((R, k) => {
        for (const e of R.events) {
          const x = steps > 1 ? e.index / (steps - 1) * (w - 2) + 1 : 1;
          g.fillStyle = EVENT_COLOUR[e.kind];
          const short = e.kind === "created";
          g.fillRect(x - dpr, k * band + (short ? band * 0.6 : 1), 2 * dpr, short ? band * 0.4 : band - 2);
        }
        if (R.n < steps) { g.fillStyle = "rgba(0,0,0,0.12)"; g.fillRect(R.n / (steps - 1) * w, k * band, w, band); }
        if (k > 0) { g.fillStyle = "#999"; g.fillRect(0, k * band, w, dpr); }
      });
      showAsImage(timeline, tlImg);
      tlX = null;
    }
    const x = (steps > 1 ? step / (steps - 1) * (w - 2) + 1 : 1) / dpr;
    if (x !== tlX) { tlX = x; tlCursor.style.transform = "translateX(" + x + "px)"; }
  }

  const stepInfo = document.getElementById("stepinfo");
  // The parts of the page near the window, kept by an IntersectionObserver. While playing, a
  // frame draws only those: the others catch up when they come near (each part redraws when
  // its step differs from the one it shows).
  const nearby = new Set();
  const nearObserver = typeof IntersectionObserver === "function" ? new IntersectionObserver((entries) => {
    for (const en of entries) {
      if (en.isIntersecting) { if (!nearby.has(en.target)) { nearby.add(en.target); dirty = true; } }
      else nearby.delete(en.target);
    }
  }, { rootMargin: "300px 0px" }) : null;
  if (nearObserver) {
    for (const P of panels) {
      for (const e of [P.status, P.map, P.lower, P.events]) nearObserver.observe(e);
      for (const key in P.plots) nearObserver.observe(P.plots[key].box);
    }
  }
  // Draws step `step`; `nearOnly`: only the parts near the window.
  function draw(nearOnly) {
    const near = (e) => !nearOnly || !nearObserver || nearby.has(e);
    for (const P of panels) {
      const i = Math.min(step, P.R.n - 1);
      if (near(P.map)) drawMap(P, i);
      for (const key in P.plots) if (near(P.plots[key].box)) drawPlot(P, key, i);
      if (near(P.lower)) { drawCorr(P, i); drawAssoc(P, i); }
      if (near(P.events)) drawEvents(P, i);
      if (near(P.status)) drawStatus(P, i);
    }
    drawTimeline();
    const R0 = runs[0];
    setText(stepInfo,
      "step " + step + " / " + (steps - 1) + " · t = " + R0.t[Math.min(step, R0.n - 1)].toFixed(1) + " s");
    frames++;
  }
  function loop(now) {
    if (playing) {
      if (lastTime !== null) acc += (now - lastTime) / 1000 * speed;
      lastTime = now;
      if (acc >= 1) {
        const k = Math.floor(acc); acc -= k;
        seek(step + k);
        if (step >= steps - 1) togglePlay();
        else if (now - urlTime > 500) writeUrl();
      }
    }
    if (dirty) { dirty = false; draw(playing); }
    requestAnimationFrame(loop);
  }
  // Without a ResizeObserver (and on a change of devicePixelRatio) the window's resize event
  // drops the sizes too.
  window.addEventListener("resize", () => { sizes.clear(); invalidate(); });

  window.smartrob = {
    steps,
    get step() { return step; },
    seek(n) { const s = seek(n); dirty = false; draw(); return s; },
    layers,
    setLayer(k, on) { setLayer(k, on); dirty = false; draw(); },
    runs: runs.map((R) => ({ title: R.title, filter: R.filter, steps: R.n, events: R.events.length })),
    // As hovering wall `id` (or null) in panel k does: its rows and columns marked in the heat map.
    hover(k, id) { panels[k].hover = id; dirty = false; draw(); },
    // How much wider than 3σ panel k draws the (α, r) bands now.
    bandFactor(k) { return panels[k].bandFactor; },
    // The rows of the heat map panel k shows now (0 without one).
    corrRows(k) { return panels[k].corrData ? panels[k].corrData.n : 0; },
    get frames() { return frames; },
    ready: false,
  };
  fromHash();
  draw();
  window.smartrob.ready = true;
  requestAnimationFrame(loop);
})();
