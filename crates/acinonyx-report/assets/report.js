"use strict";
// The acinonyx report page: a 3-D view of the reconstruction drawn on a 2-D canvas with its own
// perspective projection, and the tables and charts of the run. Everything it shows is in the JSON of
// <script id="data">. The URL hash fixes the view (see parseHash); after every draw, #status holds
// {ok, errors, frame, index, view, canvas, P}, P being the 3 x 4 matrix from world (m) to canvas pixels.
(function () {
  const D = JSON.parse(document.getElementById("data").textContent);
  const F = D.frames.length, M = D.markers.length;
  const $ = (id) => document.getElementById(id);
  const COL = { bg: "#1b1e25", grid: "#3a404c", axis: "#56606f", stick: "#f2c14e", marker: "#ff3355",
    trail: "rgba(120,190,255,0.55)", cam: "#9fe0a8", ell: "rgba(180,120,255,0.35)" };

  // ---- data access ----
  const pos = (fi, m) => {
    const k = (fi * M + m) * 3, p = D.pos;
    return p[k] === null ? null : [p[k], p[k + 1], p[k + 2]];
  };
  const cov = (fi, m) => {
    if (!D.cov) return null;
    const k = (fi * M + m) * 6, c = D.cov;
    return c[k] === null ? null : c.slice(k, k + 6);
  };
  function extent() {
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let fi = 0; fi < F; fi++) for (let m = 0; m < M; m++) {
      const p = pos(fi, m); if (!p) continue;
      for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], p[i]); hi[i] = Math.max(hi[i], p[i]); }
    }
    if (!isFinite(lo[0])) return { lo: [-1, -1, 0], hi: [1, 1, 1] };
    return { lo, hi };
  }
  const EXT = extent();
  // The body's size: the median over frames of the largest distance of a marker from the frame's centroid.
  function frameCentre(fi) {
    const c = [0, 0, 0]; let n = 0;
    for (let m = 0; m < M; m++) { const p = pos(fi, m); if (p) { c[0] += p[0]; c[1] += p[1]; c[2] += p[2]; n++; } }
    return n ? c.map((v) => v / n) : null;
  }
  const BODY = (function () {
    const r = [];
    for (let fi = 0; fi < F; fi++) {
      const c = frameCentre(fi); if (!c) continue; let d = 0;
      for (let m = 0; m < M; m++) { const p = pos(fi, m); if (p) d = Math.max(d, Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2])); }
      r.push(d);
    }
    r.sort((a, b) => a - b);
    return Math.max(0.2, r.length ? r[r.length >> 1] : 0.5);
  })();
  const CENTRE = [0, 1, 2].map((i) => (EXT.lo[i] + EXT.hi[i]) / 2);

  // ---- state from the URL hash ----
  // Unless the URL fixes a target, the orbit camera follows the animal (the current frame's centroid).
  const S = { fi: 0, view: "orbit", az: -60, el: 20, dist: 5 * BODY, target: CENTRE.slice(), follow: true, fov: 45,
    trails: true, ellipsoids: true, cameras: true, playing: false, w: 0, h: 0 };
  function parseHash() {
    const q = new URLSearchParams(location.hash.replace(/^#/, "") || location.search.replace(/^\?/, ""));
    const num = (k) => { const v = q.get(k); if (v === null) return null; const x = Number(v);
      if (!isFinite(x)) throw new Error("URL parameter " + k + "=" + v + " is not a number"); return x; };
    const fr = num("frame");
    if (fr !== null) {
      const i = D.frames.indexOf(fr);
      if (i < 0) throw new Error("frame " + fr + " is not in this reconstruction (" + D.frames[0] + ".." + D.frames[F - 1] + ")");
      S.fi = i;
    }
    if (q.get("view")) S.view = q.get("view");
    if (S.view.startsWith("cam:") && !D.cameras.some((c) => c.name === S.view.slice(4)))
      throw new Error("view " + S.view + ": no such camera");
    for (const k of ["az", "el", "dist", "fov", "w", "h"]) { const v = num(k); if (v !== null) S[k] = v; }
    if (q.get("target")) {
      const t = q.get("target").split(",").map(Number);
      if (t.length !== 3 || !t.every(isFinite)) throw new Error("target must be x,y,z");
      S.target = t; S.follow = false;
    }
    for (const k of ["trails", "ellipsoids", "cameras", "play"]) {
      const v = q.get(k); if (v !== null) S[k === "play" ? "playing" : k] = v !== "0";
    }
  }

  // ---- projection ----
  // Returns {P (3x4 row-major), near} for the current view and canvas size W x H.
  function viewMatrix(W, H) {
    let K, R, t;
    if (S.view.startsWith("cam:")) {
      const c = D.cameras.find((c) => c.name === S.view.slice(4));
      const e = camPose(c, S.fi);
      const s = Math.min(W / c.w, H / c.h), ox = (W - s * c.w) / 2, oy = (H - s * c.h) / 2;
      K = [[s * c.fx, 0, s * c.cx + ox], [0, s * c.fy, s * c.cy + oy], [0, 0, 1]];
      R = [e.R.slice(0, 3), e.R.slice(3, 6), e.R.slice(6, 9)]; t = e.t;
    } else {
      if (S.follow) { const c = frameCentre(S.fi); if (c) S.target = c; }
      const a = S.az * Math.PI / 180, el = S.el * Math.PI / 180;
      const eye = [S.target[0] + S.dist * Math.cos(el) * Math.cos(a), S.target[1] + S.dist * Math.cos(el) * Math.sin(a),
        S.target[2] + S.dist * Math.sin(el)];
      const z = norm(sub(S.target, eye));
      let x = cross(z, [0, 0, 1]); if (Math.hypot(...x) < 1e-9) x = [0, -1, 0];
      x = norm(x); const y = cross(z, x);
      R = [x, y, z]; t = R.map((r) => -dot(r, eye));
      const f = (H / 2) / Math.tan(S.fov * Math.PI / 360);
      K = [[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]];
    }
    const P = [0, 1, 2].map((i) => [0, 1, 2, 3].map((j) =>
      [0, 1, 2].reduce((s, k) => s + K[i][k] * (j < 3 ? R[k][j] : t[k]), 0)));
    return P;
  }
  function camPose(c, fi) {
    if (!c.frames) return { R: c.R[0], t: c.t[0] };
    const f = D.frames[fi];
    let best = 0;
    for (let i = 0; i < c.frames.length; i++) if (Math.abs(c.frames[i] - f) < Math.abs(c.frames[best] - f)) best = i;
    return { R: c.R[best], t: c.t[best] };
  }
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const n = Math.hypot(a[0], a[1], a[2]); return [a[0] / n, a[1] / n, a[2] / n]; };
  const NEAR = 1e-3;
  function project(P, X) {
    const w = P[2][0] * X[0] + P[2][1] * X[1] + P[2][2] * X[2] + P[2][3];
    if (!(w > NEAR)) return null;
    return [(P[0][0] * X[0] + P[0][1] * X[1] + P[0][2] * X[2] + P[0][3]) / w,
      (P[1][0] * X[0] + P[1][1] * X[1] + P[1][2] * X[2] + P[1][3]) / w, w];
  }

  // ---- drawing ----
  const canvas = $("c3d"), ctx = canvas.getContext("2d");
  let P = null;
  function line(a, b) { if (a && b) { ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); } }
  function niceStep(x) { const p = Math.pow(10, Math.floor(Math.log10(x))); const r = x / p;
    return (r < 2 ? 1 : r < 5 ? 2 : 5) * p; }
  function drawGrid() {
    const gz = D.ground_z || 0, span = Math.max(EXT.hi[0] - EXT.lo[0], EXT.hi[1] - EXT.lo[1], 2) + 2;
    const step = niceStep(span / 12);
    const x0 = Math.floor((CENTRE[0] - span / 2) / step) * step, y0 = Math.floor((CENTRE[1] - span / 2) / step) * step;
    const n = Math.ceil(span / step) + 1;
    ctx.strokeStyle = COL.grid; ctx.lineWidth = 1; ctx.beginPath();
    for (let i = 0; i <= n; i++) {
      const x = x0 + i * step, y = y0 + i * step;
      segment([x, y0, gz], [x, y0 + n * step, gz]); segment([x0, y, gz], [x0 + n * step, y, gz]);
    }
    ctx.stroke();
    ctx.lineWidth = 2;
    [[[1, 0, 0], "#c0504d"], [[0, 1, 0], "#6aa84f"], [[0, 0, 1], "#4a86e8"]].forEach(([d, c]) => {
      ctx.strokeStyle = c; ctx.beginPath(); segment([0, 0, gz], [d[0] * step, d[1] * step, gz + d[2] * step]); ctx.stroke();
    });
  }
  // A 3-D segment clipped to the near plane, then projected.
  function segment(A, B) {
    const wa = dot(P[2], A) + P[2][3], wb = dot(P[2], B) + P[2][3];
    if (wa <= 2 * NEAR && wb <= 2 * NEAR) return;
    let a = A, b = B;
    const N2 = 2 * NEAR;
    if (wa <= N2) { const s = (N2 - wa) / (wb - wa); a = A.map((v, i) => v + s * (B[i] - v)); }
    if (wb <= N2) { const s = (N2 - wb) / (wa - wb); b = B.map((v, i) => v + s * (A[i] - v)); }
    line(project(P, a), project(P, b));
  }
  function drawCameras() {
    ctx.strokeStyle = COL.cam; ctx.fillStyle = COL.cam; ctx.lineWidth = 1.5; ctx.font = "12px system-ui,sans-serif";
    const depth = S.view === "orbit" ? 0.06 * S.dist : 0.3;
    for (const c of D.cameras) {
      if (S.view === "cam:" + c.name) continue;
      const e = camPose(c, S.fi), R = e.R;
      const toWorld = (xc) => [0, 1, 2].map((j) => R[j] * (xc[0] - e.t[0]) + R[3 + j] * (xc[1] - e.t[1]) + R[6 + j] * (xc[2] - e.t[2]));
      const C = toWorld([0, 0, 0]);
      const corner = (u, v) => toWorld([(u - c.cx) / c.fx * depth, (v - c.cy) / c.fy * depth, depth]);
      const k = [corner(0, 0), corner(c.w, 0), corner(c.w, c.h), corner(0, c.h)];
      ctx.beginPath();
      for (let i = 0; i < 4; i++) { segment(C, k[i]); segment(k[i], k[(i + 1) % 4]); }
      ctx.stroke();
      const p = project(P, C); if (p) ctx.fillText(c.name, p[0] + 4, p[1] - 4);
    }
  }
  function drawTrails() {
    ctx.strokeStyle = COL.trail; ctx.lineWidth = 1;
    const n = Math.max(10, Math.round((D.fps || 60) / 4));
    ctx.beginPath();
    for (let m = 0; m < M; m++) {
      let prev = null;
      for (let fi = Math.max(0, S.fi - n); fi <= S.fi; fi++) {
        const q = pos(fi, m); const p = q && project(P, q);
        if (prev && p) { ctx.moveTo(prev[0], prev[1]); ctx.lineTo(p[0], p[1]); }
        prev = p;
      }
    }
    ctx.stroke();
  }
  function drawEllipsoids() {
    ctx.fillStyle = COL.ell;
    for (let m = 0; m < M; m++) {
      const X = pos(S.fi, m), c = cov(S.fi, m); if (!X || !c) continue;
      const p = project(P, X); if (!p) continue;
      // J = d(pixel)/dX (2 x 3); the 2-sigma ellipse of J C J^T.
      const J = [0, 1].map((r) => [0, 1, 2].map((k) => (P[r][k] - p[r] * P[2][k]) / p[2]));
      const C = [[c[0], c[1], c[2]], [c[1], c[3], c[4]], [c[2], c[4], c[5]]];
      const JC = J.map((row) => [0, 1, 2].map((k) => row[0] * C[0][k] + row[1] * C[1][k] + row[2] * C[2][k]));
      const a = dot(JC[0], J[0]), b = dot(JC[0], J[1]), d = dot(JC[1], J[1]);
      const tr = (a + d) / 2, det = Math.sqrt(Math.max(0, (a - d) * (a - d) / 4 + b * b));
      const l1 = tr + det, l2 = Math.max(0, tr - det), ang = 0.5 * Math.atan2(2 * b, a - d);
      const r1 = Math.min(2 * Math.sqrt(l1), 4 * canvas.width), r2 = Math.min(2 * Math.sqrt(l2), 4 * canvas.width);
      if (!(r1 > 0.5)) continue;
      ctx.beginPath(); ctx.ellipse(p[0], p[1], r1, Math.max(r2, 0.5), ang, 0, 2 * Math.PI); ctx.fill();
    }
  }
  function drawSkeleton() {
    const pts = D.markers.map((_, m) => { const q = pos(S.fi, m); return q && project(P, q); });
    ctx.strokeStyle = COL.stick; ctx.lineWidth = 3; ctx.lineCap = "round"; ctx.beginPath();
    for (const [a, b] of D.links) line(pts[a], pts[b]);
    ctx.stroke();
    ctx.fillStyle = COL.marker;
    for (const p of pts) if (p) { ctx.beginPath(); ctx.arc(p[0], p[1], 4, 0, 2 * Math.PI); ctx.fill(); }
  }
  function draw() {
    const W = S.w || Math.max(320, Math.min(window.innerWidth, 1400)), H = S.h || Math.max(240, Math.round(W * 0.56));
    if (canvas.width !== W || canvas.height !== H) { canvas.width = W; canvas.height = H; }
    P = viewMatrix(W, H);
    ctx.fillStyle = COL.bg; ctx.fillRect(0, 0, W, H);
    drawGrid();
    if (S.cameras) drawCameras();
    if (S.trails) drawTrails();
    if (S.ellipsoids) drawEllipsoids();
    drawSkeleton();
    $("frame").textContent = "frame " + D.frames[S.fi] + " (" + (S.fi + 1) + "/" + F + ")";
    $("scrub").value = S.fi;
    heat.update();
    charts.forEach((c) => c.draw());
    status();
  }

  // ---- status for tests and tools ----
  const errors = window.__acinonyxErrors || [];
  function status() {
    const r = canvas.getBoundingClientRect();
    $("status").textContent = JSON.stringify({ ok: errors.length === 0, errors, frame: D.frames[S.fi], index: S.fi,
      view: S.view, canvas: { left: r.left + window.scrollX, top: r.top + window.scrollY, width: canvas.width, height: canvas.height }, P });
  }

  // ---- panels ----
  function colour(v, lo, hi) {
    // A dark-to-light ramp (blue, green, yellow, red) for a heat map cell.
    const s = Math.max(0, Math.min(1, (v - lo) / Math.max(1e-9, hi - lo)));
    const stops = [[68, 119, 170], [102, 204, 170], [238, 221, 102], [238, 102, 85]];
    const x = s * 3, i = Math.min(2, Math.floor(x)), f = x - i;
    return "rgb(" + [0, 1, 2].map((k) => Math.round(stops[i][k] + f * (stops[i + 1][k] - stops[i][k]))).join(",") + ")";
  }
  const median = (v) => { if (!v.length) return null; const s = v.slice().sort((a, b) => a - b), n = s.length;
    return n % 2 ? s[(n - 1) / 2] : (s[n / 2 - 1] + s[n / 2]) / 2; };
  const heat = (function () {
    const el = $("heat"), mode = $("heatmode");
    if (!D.err) { el.innerHTML = "<p class=note>No reprojection errors in this output folder.</p>"; mode.style.display = "none"; return { update() {} }; }
    const C = D.err.cameras.length;
    const at = (fi, c, m) => D.err.data[(fi * C + c) * M + m];
    let all = null, last = "";
    function table(vals, label) {
      const flat = vals.flat().filter((v) => v !== null), hi = Math.max(1, ...flat);
      let h = "<table class=heat><tr><th></th>" + D.markers.map((m) => "<th class=m>" + esc(m) + "</th>").join("") + "</tr>";
      vals.forEach((row, c) => {
        h += "<tr><th>" + esc(D.err.cameras[c]) + "</th>" + row.map((v) => v === null ? "<td style='background:#2a2e36'></td>"
          : "<td style='background:" + colour(v, 0, hi) + "'>" + v.toFixed(1) + "</td>").join("") + "</tr>";
      });
      return h + "</table><p class=note>" + label + "; colour scale 0 – " + hi.toFixed(1) + " px.</p>";
    }
    return { update() {
      const cur = mode.value === "frame";
      const key = cur ? "f" + S.fi : "all"; if (key === last) return; last = key;
      if (cur) {
        const v = D.err.cameras.map((_, c) => D.markers.map((_, m) => at(S.fi, c, m)));
        el.innerHTML = table(v, "Reprojection error (px) at frame " + D.frames[S.fi]);
      } else {
        all = all || D.err.cameras.map((_, c) => D.markers.map((_, m) => {
          const v = []; for (let fi = 0; fi < F; fi++) { const e = at(fi, c, m); if (e !== null) v.push(e); } return median(v); }));
        el.innerHTML = table(all, "Median reprojection error (px) over all frames, per camera × marker");
      }
    } };
  })();
  function esc(s) { return String(s).replace(/[&<>"']/g, (c) => "&#" + c.charCodeAt(0) + ";"); }
  function fmt(v) { return typeof v === "number" ? (Number.isInteger(v) ? String(v) : Math.abs(v) >= 1e4 || Math.abs(v) < 1e-3 ? v.toExponential(3) : v.toPrecision(4)) : v === null || v === undefined ? "–" : esc(typeof v === "object" ? JSON.stringify(v) : v); }
  function summary() {
    const s = D.summary || {}, r = s.reprojection_px || {}, fr = s.frames || {};
    const rows = [["trial", s.trial], ["method", s.method], ["skeleton", s.skeleton], ["animal", s.animal],
      ["cameras", (s.cameras || []).join(", ") || null], ["frames", fr.start !== undefined ? fr.start + "–" + fr.end + " (" + fr.count + ")" : F],
      ["fps", s.fps], ["iterations", s.iterations], ["stop reason", s.stop_reason], ["initial cost", s.initial_cost],
      ["final cost", s.final_cost], ["observations used", s.observations_used],
      ["reprojection median / mean / p90 (px)", [r.median, r.mean, r.p90].map(fmt).join(" / ")],
      ["total seconds", s.total_seconds]].filter((x) => x[1] !== undefined && x[1] !== null);
    const light = Object.assign({}, s); delete light.solver_log;
    $("summary").innerHTML = "<table>" + rows.map(([k, v]) => "<tr><th>" + k + "</th><td>" + fmt(v) + "</td></tr>").join("") +
      "</table><details><summary>summary.json</summary><pre>" + esc(JSON.stringify(light, null, 1)) + "</pre></details>";
  }
  function terms() {
    const t = D.terms;
    if (!t || !Object.keys(t).length) { $("terms").innerHTML = "<p class=note>No per-term costs in summary.json (the triangulation baseline has none).</p>"; return; }
    const tot = Object.values(t).reduce((a, b) => a + Math.max(0, b), 0) || 1;
    $("terms").innerHTML = "<table>" + Object.entries(t).map(([k, v]) => "<tr><th>" + esc(k) + "</th><td>" + fmt(v) +
      "</td><td><span class=bar style='width:" + (200 * Math.max(0, v) / tot).toFixed(1) + "px'></span> " + (100 * v / tot).toFixed(1) + " %</td></tr>").join("") + "</table>";
  }
  const PALETTE = ["#5aa0e6", "#f2c14e", "#ff6b6b", "#6bd49e", "#c58cff", "#ff9f43", "#48dbfb", "#ee5a9a", "#a3cb38", "#b8b8b8"];
  function chart(id, T) {
    const sec = $(id);
    if (!T) { sec.innerHTML += "<p class=note>Not in this output folder.</p>"; return null; }
    if (T.error) { sec.innerHTML += "<p class=note>Could not be read: " + esc(T.error) + "</p>"; return null; }
    const cv = document.createElement("canvas"); cv.className = "chart"; sec.appendChild(cv);
    const leg = document.createElement("div"); leg.className = "note";
    leg.innerHTML = T.columns.map((c, i) => "<span style='color:" + PALETTE[i % PALETTE.length] + "'>■</span> " + esc(c)).join(" &nbsp;") + (T.unit ? " (" + esc(T.unit) + ")" : "");
    sec.appendChild(leg);
    let lo = Infinity, hi = -Infinity;
    for (const r of T.values) for (const v of r) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo)) { lo = 0; hi = 1; } if (hi === lo) { hi += 1; lo -= 1; }
    const f0 = Math.min(...T.frames), f1 = Math.max(...T.frames, f0 + 1);
    return { draw() {
      const W = cv.clientWidth || 400, H = cv.clientHeight || 220; if (cv.width !== W) { cv.width = W; cv.height = H; }
      const g = cv.getContext("2d"), L = 50, B = 18;
      const X = (f) => L + (W - L - 6) * (f - f0) / (f1 - f0), Y = (v) => 6 + (H - B - 6) * (hi - v) / (hi - lo);
      g.fillStyle = COL.bg; g.fillRect(0, 0, W, H); g.strokeStyle = COL.grid; g.fillStyle = "#9aa3b2"; g.font = "10px system-ui";
      g.beginPath(); g.moveTo(L, Y(0)); g.lineTo(W, Y(0)); g.stroke();
      g.fillText(fmt(hi), 2, 12); g.fillText(fmt(lo), 2, H - B); g.fillText(String(f0), L, H - 4); g.fillText(String(f1), W - 30, H - 4);
      T.columns.forEach((_, j) => {
        g.strokeStyle = PALETTE[j % PALETTE.length]; g.lineWidth = 1; g.beginPath(); let on = false;
        T.frames.forEach((f, i) => { const v = T.values[i][j]; if (v === null) { on = false; return; }
          if (on) g.lineTo(X(f), Y(v)); else { g.moveTo(X(f), Y(v)); on = true; } });
        g.stroke();
      });
      g.strokeStyle = "#fff"; g.beginPath(); const x = X(D.frames[S.fi]); g.moveTo(x, 0); g.lineTo(x, H - B); g.stroke();
    } };
  }

  // ---- interaction ----
  const scrub = $("scrub"); scrub.max = F - 1;
  scrub.addEventListener("input", () => { S.fi = Number(scrub.value); draw(); });
  const play = $("play");
  function setPlaying(p) { S.playing = p; play.textContent = p ? "❚❚ pause" : "▶ play"; }
  play.addEventListener("click", () => setPlaying(!S.playing));
  let lastT = 0;
  function tick(t) {
    if (S.playing && t - lastT >= 1000 / Math.min(60, D.fps || 30)) { lastT = t; S.fi = (S.fi + 1) % F; draw(); }
    requestAnimationFrame(tick);
  }
  const sel = $("viewsel");
  sel.innerHTML = "<option value=orbit>orbit</option>" + D.cameras.map((c) => "<option value='cam:" + esc(c.name) + "'>through " + esc(c.name) + "</option>").join("");
  sel.addEventListener("change", () => { S.view = sel.value; draw(); });
  for (const k of ["trails", "ellipsoids", "cameras"]) {
    const cb = $("cb_" + k); cb.addEventListener("change", () => { S[k] = cb.checked; draw(); });
  }
  $("heatmode").addEventListener("change", draw);
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag[0], dy = e.clientY - drag[1]; drag = [e.clientX, e.clientY];
    if (S.view !== "orbit") { S.view = "orbit"; sel.value = "orbit"; }
    S.az -= dx * 0.4; S.el = Math.max(-89, Math.min(89, S.el + dy * 0.4)); draw();
  });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); S.dist *= Math.exp(e.deltaY * 0.001); draw(); }, { passive: false });
  window.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" && e.target.type !== "range") return;
    if (e.key === " ") { setPlaying(!S.playing); e.preventDefault(); }
    else if (e.key === "ArrowRight") { S.fi = Math.min(F - 1, S.fi + 1); draw(); }
    else if (e.key === "ArrowLeft") { S.fi = Math.max(0, S.fi - 1); draw(); }
  });
  window.addEventListener("resize", draw);
  window.addEventListener("hashchange", () => { try { parseHash(); } catch (e) { errors.push(String(e.message || e)); } draw(); });

  // ---- start ----
  let charts = [];
  try { parseHash(); } catch (e) { errors.push(String(e.message || e)); }
  $("title").textContent = "acinonyx report — " + D.name;
  document.title = "acinonyx — " + D.name;
  summary(); terms();
  charts = [chart("torques", D.torques), chart("grf", D.grf)].filter(Boolean);
  sel.value = S.view;
  for (const k of ["trails", "ellipsoids", "cameras"]) $("cb_" + k).checked = S[k];
  if (!D.cov) $("cb_ellipsoids").parentNode.style.display = "none";
  setPlaying(S.playing);
  draw();
  requestAnimationFrame(tick);
})();
