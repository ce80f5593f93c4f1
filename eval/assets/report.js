// report.html: the trials table and the replay of one trial (plain JavaScript, a canvas).
// The data block (eval/html.py, page_data) holds every trial's row and its packed replay;
// a replay is unpacked (base64, zlib through DecompressionStream, int16) when opened.
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("data").textContent);
  const COLS = DATA.columns;
  const Q = 0.01; // eval.html.QUANTUM [m]
  const INF = 32767; // eval.html._INF
  const KINDS = ["pursuer_obstacle", "pursuer_pursuer", "evader_obstacle", "pursuer_evader",
    "evader_evader"]; // pursuit_env.physics.CONTACT_KINDS
  const LABEL = { grid: "grid", method: "method", evader: "evader", scenario: "scenario",
    n_pursuers: "n", init: "init", seed: "seed", outcome: "outcome", success: "success",
    capture_time: "t_c [s]", collisions: "contacts", escapable: "escapable" };
  const NUMERIC = new Set(["n_pursuers", "seed", "success", "capture_time", "collisions",
    "escapable"]);
  const COLOR = { pursuer: "#1f5fd6", evader: "#e0201c", obstacle: "#9aa3ad",
    mover: "#e3a21a", hull: "#8a5cf5", zone: "#1b8a2e", contact: "#d00000" };
  const SERIES = [["d_c", "#1f77b4"], ["d_e", "#ff7f0e"], ["D_o", "#2ca02c"], ["D_p", "#d62728"]];
  const showGrid = DATA.grids.length > 1 || (DATA.grids[0] && DATA.grids[0].label !== "");
  const shown = COLS.filter((c) => c !== "grid" || showGrid);
  const col = Object.fromEntries(COLS.map((c, k) => [c, k]));
  const esc = (s) => String(s).replace(/[&<>"]/g, (c) =>
    ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);

  // ------------------------------------------------------------------ trials table
  const PAGE = 250; // rows drawn at a time: a table of thousands stays quick to lay out
  const state = { sort: null, dir: 1, filters: {}, page: 0 };

  function text(row, c) {
    const v = row[col[c]];
    if (c === "grid") return DATA.grids[v].label;
    if (c === "success" || c === "escapable") return v ? "yes" : "no";
    if (c === "capture_time") return v === null ? "–" : v.toFixed(2);
    return String(v);
  }

  function matches(row, c, f) {
    const m = /^\s*(<=|>=|<|>|=)\s*(-?[\d.]+)\s*$/.exec(f);
    if (m && NUMERIC.has(c)) {
      const v = row[col[c]];
      if (v === null) return false;
      const x = parseFloat(m[2]);
      return { "<": v < x, ">": v > x, "<=": v <= x, ">=": v >= x, "=": v === x }[m[1]];
    }
    return text(row, c).toLowerCase().includes(f.toLowerCase());
  }

  function buildTable() {
    const root = document.getElementById("trials");
    const notes = DATA.grids.filter((g) => g.skipped > 0).map((g) =>
      `<div class="note">${esc(g.label || "trials.csv")}: ${g.skipped} damaged line(s) ` +
      "of trials.csv skipped</div>").join("");
    const head = shown.map((c) => `<th data-c="${c}">${esc(LABEL[c])}</th>`).join("");
    const filt = shown.map((c) => `<th><input data-c="${c}" placeholder="filter"></th>`).join("");
    root.innerHTML = notes + '<div class="bar"><span id="count"></span>' +
      '<span class="pager"><button id="prev">◀</button> <span id="pageno"></span> ' +
      '<button id="next">▶</button></span>' +
      "<span>click a trial to replay it; filters take text or &lt;, &gt;, = a number</span>" +
      '</div><div class="scroll"><table><thead><tr>' + head +
      "<th>replay</th></tr><tr class=\"filters\">" + filt +
      "<th></th></tr></thead><tbody></tbody></table></div>";
    root.querySelector("thead tr").addEventListener("click", (e) => {
      const c = e.target.dataset.c;
      if (!c) return;
      state.dir = state.sort === c ? -state.dir : 1;
      state.sort = c;
      state.page = 0;
      renderRows();
    });
    root.querySelector("thead tr.filters").addEventListener("input", (e) => {
      state.filters[e.target.dataset.c] = e.target.value;
      state.page = 0;
      renderRows();
    });
    document.getElementById("prev").onclick = () => { state.page -= 1; renderRows(); };
    document.getElementById("next").onclick = () => { state.page += 1; renderRows(); };
    root.querySelector("tbody").addEventListener("click", (e) => {
      const tr = e.target.closest("tr");
      if (tr) openReplay(Number(tr.dataset.i));
    });
    renderRows();
  }

  function renderRows() {
    const rows = DATA.trials;
    let idx = rows.map((_, i) => i);
    for (const [c, f] of Object.entries(state.filters)) {
      if (f.trim()) idx = idx.filter((i) => matches(rows[i], c, f.trim()));
    }
    if (state.sort) {
      const k = col[state.sort];
      const d = state.dir;
      idx.sort((a, b) => {
        const x = rows[a][k], y = rows[b][k];
        if (x === y) return a - b;
        if (x === null) return 1;
        if (y === null) return -1;
        return (x < y ? -1 : 1) * d;
      });
    }
    document.querySelectorAll("#trials th[data-c]").forEach((th) => {
      const c = th.dataset.c;
      th.textContent = LABEL[c] + (state.sort === c ? (state.dir > 0 ? " ▲" : " ▼") : "");
    });
    const pages = Math.max(1, Math.ceil(idx.length / PAGE));
    state.page = Math.max(0, Math.min(state.page, pages - 1));
    const first = state.page * PAGE;
    const html = idx.slice(first, first + PAGE).map((i) => {
      const r = rows[i];
      const fail = r[col.success] ? "" : "fail";
      const cells = shown.map((c) =>
        `<td class="${c}">${esc(text(r, c))}</td>`).join("");
      const rep = DATA.replays[i] ? "<td>▶</td>" : '<td class="norec">no recording</td>';
      return `<tr data-i="${i}" class="${fail}">${cells}${rep}</tr>`;
    });
    document.querySelector("#trials tbody").innerHTML = html.join("");
    document.getElementById("count").textContent = `${idx.length} of ${rows.length} trials`;
    document.getElementById("pageno").textContent = idx.length > PAGE
      ? `rows ${first + 1}–${Math.min(first + PAGE, idx.length)}, page ${state.page + 1} of ${pages}`
      : "";
    document.getElementById("prev").disabled = state.page === 0;
    document.getElementById("next").disabled = state.page >= pages - 1;
  }

  // ------------------------------------------------------------------ replay data
  async function unpack(r) {
    if (r.u) return r.u;
    const raw = atob(r.blob);
    const bin = new Uint8Array(raw.length);
    for (let k = 0; k < raw.length; k++) bin[k] = raw.charCodeAt(k);
    const stream = new Blob([bin]).stream().pipeThrough(new DecompressionStream("deflate"));
    const buf = await new Response(stream).arrayBuffer();
    const F = r.frames, N = r.first.length, M = r.first_movers.length;
    let off = 0;
    const take = (Type, len) => {
      const a = new Type(buf, off, len);
      off += a.byteLength;
      return a;
    };
    const dpos = take(Int16Array, (F - 1) * N * 2);
    const dmov = take(Int16Array, (F - 1) * M * 2);
    const met = take(Int16Array, F * 4);
    const enc = take(Int8Array, F);
    const integrate = (first, d, count) => {
      const out = new Float64Array(F * count * 2);
      const acc = new Int32Array(count * 2);
      for (let i = 0; i < count; i++) {
        acc[2 * i] = Math.round(first[i][0] / Q);
        acc[2 * i + 1] = Math.round(first[i][1] / Q);
      }
      for (let f = 0; f < F; f++) {
        if (f > 0) for (let k = 0; k < count * 2; k++) acc[k] += d[(f - 1) * count * 2 + k];
        for (let k = 0; k < count * 2; k++) out[f * count * 2 + k] = acc[k] * Q;
      }
      return out;
    };
    const t = new Float64Array(F);
    for (let f = 0; f < F; f++) t[f] = f === F - 1 ? r.t_end : f * r.stride * r.dt;
    const metrics = new Float64Array(F * 4);
    for (let k = 0; k < F * 4; k++) metrics[k] = met[k] === INF ? NaN : met[k] * Q;
    r.u = { F, N, M, t, enc, metrics, pos: integrate(r.first, dpos, N),
      mov: integrate(r.first_movers, dmov, M) };
    return r.u;
  }

  const stepTime = (r, step) => (step >= r.steps ? r.t_end : step * r.dt);
  const robotName = (r, i) => (i < r.n ? `pursuer_${i}` : `evader_${i - r.n}`);

  // ------------------------------------------------------------------ replay view
  const W = 520, H = 520, CW = 520, CH = 150;
  const view = { i: -1, r: null, u: null, f: 0, time: 0, playing: false, speed: 10, last: 0 };
  window.report = { view, openReplay, data: DATA };

  function transform(r, u) {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let k = 0; k < u.pos.length; k += 2) {
      x0 = Math.min(x0, u.pos[k]); x1 = Math.max(x1, u.pos[k]);
      y0 = Math.min(y0, u.pos[k + 1]); y1 = Math.max(y1, u.pos[k + 1]);
    }
    const scene = DATA.scenes[r.scene];  // the paths and the obstacles (the space limit
    for (const o of scene.obstacles.concat(scene.movers)) {  // may be far: drawn where it is)
      for (const [x, y] of o) {
        x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
      }
    }
    for (let k = 0; k < u.mov.length; k += 2) {  // a mover's vertices span its offsets
      const j = (k / 2) % u.M, o = scene.movers[j];
      for (const [x, y] of o) {
        x0 = Math.min(x0, x + u.mov[k]); x1 = Math.max(x1, x + u.mov[k]);
        y0 = Math.min(y0, y + u.mov[k + 1]); y1 = Math.max(y1, y + u.mov[k + 1]);
      }
    }
    const pad = Math.max(1, r.capture_radius);
    x0 -= pad; y0 -= pad; x1 += pad; y1 += pad;
    const s = Math.min(W / (x1 - x0), H / (y1 - y0));
    const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    return { s, ox: W / 2 - s * cx, oy: H / 2 + s * cy }; // px = ox + s x, py = oy - s y
  }

  function hull(points) {
    const p = points.slice().sort((a, b) => a[0] - b[0] || a[1] - b[1]);
    if (p.length < 3) return p;
    const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    const lower = [], upper = [];
    for (const q of p) {
      while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], q) <= 0) lower.pop();
      lower.push(q);
    }
    for (const q of p.slice().reverse()) {
      while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], q) <= 0) upper.pop();
      upper.push(q);
    }
    return lower.slice(0, -1).concat(upper.slice(0, -1));
  }

  function draw() {
    const { r, u, f } = view;
    const cv = document.getElementById("world");
    const g = cv.getContext("2d");
    const T = view.T;
    const X = (x) => T.ox + T.s * x, Y = (y) => T.oy - T.s * y;
    const poly = (pts, dx = 0, dy = 0) => {
      g.beginPath();
      pts.forEach((p, k) => (k ? g.lineTo : g.moveTo).call(g, X(p[0] + dx), Y(p[1] + dy)));
      g.closePath();
    };
    g.fillStyle = "#ffffff";
    g.fillRect(0, 0, W, H);
    const scene = DATA.scenes[r.scene];
    if (scene.space_limit) {
      const [a, b, c, d] = scene.space_limit;
      g.setLineDash([6, 4]); g.strokeStyle = "#7a828c"; g.lineWidth = 1;
      g.strokeRect(X(a), Y(d), (c - a) * T.s, (d - b) * T.s);
      g.setLineDash([]);
    }
    g.fillStyle = COLOR.obstacle;
    for (const o of scene.obstacles) { poly(o); g.fill(); }
    g.fillStyle = COLOR.mover; g.strokeStyle = "#9a6a00";
    scene.movers.forEach((o, j) => {
      poly(o, u.mov[(f * u.M + j) * 2], u.mov[(f * u.M + j) * 2 + 1]);
      g.fill(); g.stroke();
    });
    const P = (i, fr = f) => [u.pos[(fr * u.N + i) * 2], u.pos[(fr * u.N + i) * 2 + 1]];
    g.lineWidth = 1.5;
    for (let i = 0; i < u.N; i++) {  // trails
      g.strokeStyle = i < r.n ? "rgba(31,95,214,0.35)" : "rgba(224,32,28,0.35)";
      g.beginPath();
      for (let k = 0; k <= f; k++) {
        const p = P(i, k);
        (k ? g.lineTo : g.moveTo).call(g, X(p[0]), Y(p[1]));
      }
      g.stroke();
    }
    const t = u.t[f];
    const pursuers = [];
    for (let i = 0; i < r.n; i++) pursuers.push(P(i));
    if (pursuers.length >= 3) {  // the hull: filled and solid while encircled
      poly(hull(pursuers));
      g.strokeStyle = COLOR.hull; g.lineWidth = 1.5;
      if (u.enc[f]) { g.fillStyle = "rgba(138,92,245,0.15)"; g.fill(); g.stroke(); }
      else { g.setLineDash([5, 4]); g.stroke(); g.setLineDash([]); }
    }
    for (let i = r.n; i < u.N; i++) {  // capture zones of the evaders in play
      const tc = r.captures[i - r.n];
      if (tc !== null && tc !== undefined && tc <= t) continue;
      const p = P(i);
      g.beginPath(); g.arc(X(p[0]), Y(p[1]), r.capture_radius * T.s, 0, 2 * Math.PI);
      g.setLineDash([3, 3]); g.strokeStyle = COLOR.zone; g.lineWidth = 1; g.stroke();
      g.setLineDash([]);
    }
    if (r.limited_views) {
      g.strokeStyle = "rgba(31,95,214,0.3)"; g.setLineDash([2, 4]);
      for (const p of pursuers) {
        g.beginPath(); g.arc(X(p[0]), Y(p[1]), r.sensing_range * T.s, 0, 2 * Math.PI); g.stroke();
      }
      g.setLineDash([]);
    }
    const lo = f > 0 ? (f - 1) * r.stride : -1, hi = f === r.frames - 1 ? r.steps : f * r.stride;
    const touching = new Set();
    for (const [step, , a, b] of r.contacts) {
      if (step > lo && step <= hi) { touching.add(a); if (b >= 0) touching.add(b); }
    }
    for (let i = 0; i < u.N; i++) {  // robots last, on top
      const p = P(i);
      const rad = Math.max(4, r.radius[i] * T.s);
      g.beginPath(); g.arc(X(p[0]), Y(p[1]), rad, 0, 2 * Math.PI);
      g.fillStyle = i < r.n ? COLOR.pursuer : COLOR.evader; g.fill();
      if (i >= r.n) {
        const tc = r.captures[i - r.n];
        if (tc !== null && tc !== undefined && tc <= t) {
          g.beginPath(); g.arc(X(p[0]), Y(p[1]), rad + 3, 0, 2 * Math.PI);
          g.strokeStyle = COLOR.zone; g.lineWidth = 2; g.stroke();
        }
      }
      if (touching.has(i)) {
        g.beginPath(); g.arc(X(p[0]), Y(p[1]), rad + 5, 0, 2 * Math.PI);
        g.strokeStyle = COLOR.contact; g.lineWidth = 2.5; g.stroke();
      }
    }
    g.fillStyle = "#1d232b"; g.font = "13px system-ui, sans-serif";
    g.fillText(`t = ${t.toFixed(2)} s`, 8, 16);
    drawCurves();
    document.getElementById("scrub").value = String(f);
    document.getElementById("clock").textContent =
      `${t.toFixed(2)} / ${r.t_end.toFixed(2)} s (frame ${f + 1}/${r.frames})`;
  }

  function drawCurves() {
    const { r, u, f } = view;
    const cv = document.getElementById("curves");
    const g = cv.getContext("2d");
    g.fillStyle = "#ffffff"; g.fillRect(0, 0, CW, CH);
    let lo = 0, hi = 1;
    for (const v of u.metrics) if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    const L = 34, R = CW - 8, Tp = 8, B = CH - 20;
    const X = (t) => L + (R - L) * (r.t_end > 0 ? t / r.t_end : 0);
    const Y = (v) => B - (B - Tp) * (v - lo) / (hi - lo);
    g.strokeStyle = "#c8ced6"; g.lineWidth = 1;
    g.beginPath(); g.moveTo(L, Y(0)); g.lineTo(R, Y(0)); g.stroke();
    g.strokeRect(L, Tp, R - L, B - Tp);
    g.fillStyle = "#555"; g.font = "11px system-ui, sans-serif";
    g.fillText(hi.toFixed(1), 2, Tp + 8); g.fillText(lo.toFixed(1), 2, B);
    g.fillText("m", 2, (Tp + B) / 2);
    SERIES.forEach(([name, c], k) => {
      g.strokeStyle = c; g.lineWidth = 1.4; g.beginPath();
      let open = false;
      for (let q = 0; q < u.F; q++) {
        const v = u.metrics[q * 4 + k];
        if (!Number.isFinite(v)) { open = false; continue; }
        (open ? g.lineTo : g.moveTo).call(g, X(u.t[q]), Y(v));
        open = true;
      }
      g.stroke();
      g.fillStyle = c; g.fillText(name, L + 6 + 40 * k, CH - 5);
    });
    g.fillStyle = COLOR.contact;
    for (const [step] of r.contacts) g.fillRect(X(stepTime(r, step)) - 1, B - 6, 2, 6);
    g.strokeStyle = "#111"; g.lineWidth = 1;
    g.beginPath(); g.moveTo(X(u.t[f]), Tp); g.lineTo(X(u.t[f]), B); g.stroke();
  }

  function seekTime(time) {
    const t = view.u.t;
    let a = 0, b = t.length - 1;
    while (a < b) { const m = (a + b + 1) >> 1; if (t[m] <= time) a = m; else b = m - 1; }
    view.f = a;
    view.time = time;
    draw();
  }

  function tick(now) {
    if (!view.playing) return;
    const dt = Math.min(0.1, (now - view.last) / 1000);
    view.last = now;
    const time = view.time + dt * view.speed;
    if (time >= view.r.t_end) { seekTime(view.r.t_end); setPlaying(false); return; }
    seekTime(time);
    requestAnimationFrame(tick);
  }

  function setPlaying(on) {
    if (on && view.f >= view.r.frames - 1) { view.f = 0; view.time = 0; }
    view.playing = on;
    document.getElementById("play").textContent = on ? "❚❚ pause" : "▶ play";
    if (on) { view.last = performance.now(); requestAnimationFrame(tick); }
  }

  function command(i) {
    const row = DATA.trials[i];
    const q = (s) => (/^[\w./:=-]+$/.test(s) ? s : `'${String(s).replace(/'/g, "'\\''")}'`);
    const v = (c) => row[col[c]];
    return `${DATA.grids[v("grid")].demo} --scenario ${q(v("scenario"))} --method ` +
      `${q(v("method"))} --evader ${q(v("evader"))} --pursuers ${v("n_pursuers")} ` +
      `--init ${q(v("init"))} --seed ${v("seed")}`;
  }

  function events(r) {
    const items = r.contacts.map(([step, kind, a, b]) => [stepTime(r, step),
      `contact ${esc(KINDS[kind])} (${robotName(r, a)} – ${b >= 0 ? robotName(r, b) : "obstacle"})`]);
    r.captures.forEach((tc, k) => { if (tc !== null) items.push([tc, `evader_${k} captured`]); });
    if (r.encirclement !== null) items.push([r.encirclement, "first encircled (t_e)"]);
    items.sort((a, b) => a[0] - b[0]);
    const li = items.map(([t, s]) => `<li>t = ${t.toFixed(2)} s: ${s}</li>`);
    return li.length ? `<ul>${li.join("")}</ul>` : "<p>no contact, no capture</p>";
  }

  async function openReplay(i) {
    const box = document.getElementById("replay");
    const row = DATA.trials[i];
    const r = DATA.replays[i];
    const title = shown.filter((c) => c !== "grid" || showGrid)
      .map((c) => `${LABEL[c]} ${esc(text(row, c))}`).join(" · ");
    view.playing = false;
    view.opening = i;
    box.hidden = false;
    const cmd = command(i);
    const head = `<div class="head"><h3>${title}</h3><button id="close">✕ close</button></div>`;
    const copy = `<div class="cmd"><code id="cmd">${esc(cmd)}</code>` +
      '<button id="copy">copy</button></div>';
    if (!r) {
      box.innerHTML = head + "<p><strong>no recording</strong> of this trial (its file is " +
        "missing or damaged); run it alone:</p>" + copy;
      bindCommon(cmd);
      return;
    }
    box.innerHTML = head + "<p>unpacking the replay…</p>";  // never the last trial's
    bindCommon(cmd);
    const u = await unpack(r);
    if (view.opening !== i) return;  // another trial was clicked meanwhile
    Object.assign(view, { i, r, u, f: 0, time: 0, T: transform(r, u) });
    const marks = [];
    const pct = (t) => (r.t_end > 0 ? (100 * t) / r.t_end : 0).toFixed(2);
    for (const [step] of r.contacts) {
      marks.push(`<span class="contact" title="contact" style="left:${pct(stepTime(r, step))}%"></span>`);
    }
    r.captures.forEach((tc) => {
      if (tc !== null) marks.push(`<span class="capture" title="capture" style="left:${pct(tc)}%"></span>`);
    });
    if (r.encirclement !== null) {
      marks.push(`<span class="encircle" title="encircled" style="left:${pct(r.encirclement)}%"></span>`);
    }
    const dp = [...new Set(r.dynamics.slice(0, r.n))].join("/");
    const de = [...new Set(r.dynamics.slice(r.n))].join("/");
    const dyn = dp === de ? dp : `${dp} (pursuers), ${de} (evaders)`;
    box.innerHTML = head + '<div class="body"><div>' +
      `<canvas id="world" width="${W}" height="${H}"></canvas>` +
      '<div class="controls"><button id="play">▶ play</button>' +
      '<select id="speed">' + [0.5, 1, 2, 5, 10, 20, 50].map((s) =>
        `<option value="${s}"${s === view.speed ? " selected" : ""}>${s}×</option>`).join("") +
      '</select><span id="clock"></span></div>' +
      `<div class="timeline">${marks.join("")}</div>` +
      `<input id="scrub" type="range" min="0" max="${r.frames - 1}" step="1" value="0">` +
      `<canvas id="curves" width="${CW}" height="${CH}"></canvas></div>` +
      '<div class="side"><p><strong>' + esc(text(row, "outcome")) + "</strong>, " +
      `${r.n} pursuers, ${u.N - r.n} evader(s), dynamics ${esc(dyn)}` +
      (r.limited_views ? `, limited views (sensing range ${r.sensing_range} m)` : "") +
      `; r_c = ${r.capture_radius} m.</p>` +
      `<p><span class="swatch" style="background:${COLOR.pursuer}"></span>pursuers ` +
      `<span class="swatch" style="background:${COLOR.evader}"></span>evaders ` +
      `<span class="swatch" style="background:${COLOR.mover}"></span>moving obstacles ` +
      `<span class="swatch" style="background:${COLOR.hull}"></span>hull (filled: encircled) ` +
      `<span class="swatch" style="background:${COLOR.zone}"></span>capture zone ` +
      `<span class="swatch" style="background:${COLOR.contact}"></span>contact</p>` +
      "<h4>Events</h4>" + events(r) + "<h4>Run it alone</h4>" + copy + "</div></div>";
    const world = document.getElementById("world");
    world.dataset.transform = JSON.stringify(view.T);
    document.getElementById("play").onclick = () => setPlaying(!view.playing);
    document.getElementById("speed").onchange = (e) => { view.speed = Number(e.target.value); };
    document.getElementById("scrub").oninput = (e) => {
      const f = Number(e.target.value);
      view.f = f; view.time = u.t[f]; draw();
    };
    document.getElementById("curves").onclick = (e) => {
      const x = e.offsetX, L = 34, R = CW - 8;
      seekTime(Math.max(0, Math.min(1, (x - L) / (R - L))) * r.t_end);
    };
    bindCommon(cmd);
    draw();
    setPlaying(true);
  }

  function bindCommon(cmd) {
    document.getElementById("close").onclick = () => {
      view.playing = false;
      document.getElementById("replay").hidden = true;
    };
    const btn = document.getElementById("copy");
    if (!btn) return;  // the replay is still unpacking
    btn.onclick = async () => {
      try {
        await navigator.clipboard.writeText(cmd);
        btn.textContent = "copied";
      } catch (err) {  // no clipboard access (a browser setting): select it instead
        const range = document.createRange();
        range.selectNodeContents(document.getElementById("cmd"));
        const sel = window.getSelection();
        sel.removeAllRanges();
        sel.addRange(range);
        btn.textContent = "selected: Ctrl-C";
      }
    };
  }

  document.addEventListener("keydown", (e) => {
    const box = document.getElementById("replay");
    if (box.hidden) return;
    if (e.key === "Escape") document.getElementById("close").click();
    if (e.key === " " && view.r && e.target.tagName !== "INPUT") {
      e.preventDefault();
      setPlaying(!view.playing);
    }
  });

  buildTable();
})();
