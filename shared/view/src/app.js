// hrc view: draws the frames the server sends. No libraries, nothing fetched but this server.
"use strict";

const $ = (id) => document.getElementById(id);
const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
const fix = (x, n) => (x == null || !isFinite(x) ? "–" : Number(x).toFixed(n));
const STATE_COLOR = { open: "var(--open)", claimed: "var(--claimed)", stamped: "var(--stamped)", tied: "var(--tied)", done: "var(--done)" };
const EVENT_COLOR = { trial_started: "#1d2430", committed: "#f0a030", stamp_started: "#f0a030", stamped: "#3a8fd8", robot_done: "#2e9e5b", tied: "#9a5cc6", trial_ended: "#1d2430" };
const CHART_SECONDS = 30, CHART_LINES = 8;

// What tests and benchmarks read: counts, render times (also as Performance API measures).
window.hrc = { frames: 0, snapshots: 0, errors: 0, renderMs: [], partMs: {}, last: null, info: null };

let info = null;
let history = {};        // human -> [{t, p}]
let bounds = null;       // the drawing's extent, fixed per goal set
let goalKey = "";

let boxSize = 0.08;      // m, the boxes' side: 0.8 of the closest two goals' spacing, at most 8 cm
let peaks = {};          // human -> per-goal peak probability over the chart's history

function computeBoxSize(goals) {
  let size = 0.08;
  for (let i = 0; i < goals.length; i++) for (let j = i + 1; j < goals.length; j++) {
    const a = goals[i].position, c = goals[j].position;
    size = Math.min(size, 0.8 * Math.hypot(a[0] - c[0], a[1] - c[1]));
  }
  return size;
}

function goalColor(i, n) { return `hsl(${(i * 137.508) % 360} 65% 45%)`; }

function computeBounds(goals) {
  const xs = [0, 0.3, ...goals.map((g) => g.position[0])], ys = [0, ...goals.map((g) => g.position[1])];
  const zs = [0, ...goals.map((g) => g.position[2])];
  const pad = 0.25;
  return { x0: Math.min(...xs) - pad, x1: Math.max(...xs) + pad, y0: Math.min(...ys) - pad, y1: Math.max(...ys) + pad,
           z0: Math.min(...zs, -0.5) - 0.1, z1: Math.max(...zs, 0.6) + 0.1 };
}

// Projections: from above, x (toward the person) points down the page and y (the robot's left) to
// the right; from the side, x to the right and z up.
function topXY(p, w, h) {
  const b = bounds, s = Math.min(w / (b.y1 - b.y0), h / (b.x1 - b.x0));
  const ox = (w - s * (b.y1 - b.y0)) / 2, oy = (h - s * (b.x1 - b.x0)) / 2;
  return [ox + s * (p[1] - b.y0), oy + s * (p[0] - b.x0), s];
}
function sideXY(p, w, h) {
  const b = bounds, s = Math.min(w / (b.x1 - b.x0), h / (b.z1 - b.z0));
  const ox = (w - s * (b.x1 - b.x0)) / 2, oy = (h - s * (b.z1 - b.z0)) / 2;
  return [ox + s * (p[0] - b.x0), oy + s * (b.z1 - p[2]), s];
}

function drawView(svg, proj, w, h, f, view) {
  const out = [];
  const [bx, by, s] = proj([0, 0, 0], w, h);
  out.push(`<rect x="0" y="0" width="${w}" height="${h}" fill="#fbfcfd"/>`);
  // The table: a band under the boxes.
  if (f.goals.length) {
    const zt = Math.min(...f.goals.map((g) => g.position[2])) - 0.03;
    if (view === "side") {
      const [x0, y0] = proj([bounds.x0, 0, zt], w, h), [x1] = proj([bounds.x1, 0, zt], w, h);
      out.push(`<rect x="${x0}" y="${y0}" width="${x1 - x0}" height="6" fill="#e6dccb"/>`);
    }
  }
  out.push(`<circle cx="${bx}" cy="${by}" r="${0.07 * s}" fill="#cbd2dc" stroke="#8e99a8"/><text x="${bx + 0.08 * s}" y="${by - 4}" fill="#8e99a8" font-size="11">robot base</text>`);
  // The protective separation distance around the arm's links first, so the boxes' colours show
  // through it.
  const capsules = (a, pass) => {
    const sp = a.protective_distance || 0;
    if (pass === "halo" && !sp) return;
    a.links.forEach((l) => {
      const [x0, y0] = proj(l.slice(0, 3), w, h), [x1, y1] = proj(l.slice(3, 6), w, h);
      const r = pass === "halo" ? l[6] + sp : l[6];
      const stroke = pass === "halo" ? "var(--halo)" : "var(--arm)";
      out.push(`<line class="${pass}" x1="${x0}" y1="${y0}" x2="${x1}" y2="${y1}" stroke="${stroke}" stroke-width="${2 * r * s}" stroke-linecap="round" opacity="${pass === "link" ? 0.85 : 1}"/>`);
    });
  };
  f.arms.forEach((a) => capsules(a, "halo"));
  // Boxes, sized to their spacing (computed once per goal set).
  const n = f.goals.length, size = boxSize;
  f.goals.forEach((g) => {
    const [x, y] = proj(g.position, w, h), d = size * s;
    const title = n <= 64 ? `<title>${esc(g.id)}: ${g.state}</title>` : "";
    out.push(`<rect class="box" data-goal="${esc(g.id)}" data-state="${g.state}" x="${x - d / 2}" y="${y - d / 2}" width="${d}" height="${d}" rx="2" fill="${STATE_COLOR[g.state]}" stroke="#5c6675" stroke-width="0.8">${title}</rect>`);
    if (n <= 16 && view === "top") out.push(`<text x="${x}" y="${y + d / 2 + 12}" font-size="11" text-anchor="middle" fill="#5c6675">${esc(g.id)}</text>`);
  });
  // The arm's links over the boxes, then the tool.
  f.arms.forEach((a) => {
    capsules(a, "link");
    const [tx, ty] = proj(a.tool, w, h);
    out.push(`<circle class="tool" cx="${tx}" cy="${ty}" r="4" fill="#fff" stroke="#1d2430" stroke-width="2"/>`);
  });
  // Hands, each with its trail.
  f.hands.forEach((hd) => {
    if (hd.trail.length > 1) {
      const pts = hd.trail.map((p) => proj(p, w, h).slice(0, 2).join(",")).join(" ");
      out.push(`<polyline points="${pts}" fill="none" stroke="var(--hand)" stroke-width="1.5" opacity="0.45"/>`);
    }
    const [x, y] = proj(hd.position, w, h);
    const stale = hd.age > 0.5;
    out.push(`<circle class="hand" data-human="${esc(hd.human)}" cx="${x.toFixed(2)}" cy="${y.toFixed(2)}" r="${Math.max(4, 0.025 * s)}" fill="${stale ? "#fff" : "var(--hand)"}" stroke="var(--hand)" stroke-width="2"><title>${esc(hd.human)}</title></circle>`);
    if (view === "top") out.push(`<text x="${x + 8}" y="${y - 8}" font-size="11" fill="var(--hand)">${esc(hd.human)}</text>`);
  });
  svg.innerHTML = out.join("");
}

// The robot's panel is built once per arm and then only updated, so a button is never replaced
// under a pointer that is clicking it.
function drawArms(f) {
  const el = $("arms");
  if (!f.arms.length) return;
  if (el.dataset.built !== "1") { el.innerHTML = "<h2>The robot</h2>"; el.dataset.built = "1"; }
  f.arms.forEach((a) => {
    let row = document.getElementById(`arm-${a.arm}`);
    if (!row) {
      row = document.createElement("div");
      row.className = "arm";
      row.id = `arm-${a.arm}`;
      row.innerHTML = `<span class="mode" id="mode-${esc(a.arm)}"></span><span class="why"></span><span class="act"></span><span class="facts"></span>`;
      el.appendChild(row);
    }
    const cmd = a.command ? `command ${a.command.action}, ${fix(1000 * a.command.age, 0)} ms ago` +
      (a.command.belief_age != null ? `, belief age ${fix(1000 * a.command.belief_age, 1)} ms` : "") +
      (a.command.coalesced ? `, ${a.command.coalesced} coalesced` : "") : "no command seen";
    row.dataset.mode = a.mode;
    const m = row.querySelector(".mode");
    m.className = `mode ${a.mode}`;
    m.textContent = a.mode.replace("_", " ");
    row.querySelector(".why").textContent = `${a.arm}: ${a.why}`;
    row.querySelector(".facts").textContent = `tool ${fix(a.speed, 3)} m/s · protective separation ` +
      `${a.protective_distance == null ? "off" : fix(a.protective_distance, 3) + " m"} · closest hand ` +
      `${a.separation == null ? "none" : fix(a.separation, 3) + " m"} · state ${fix(1000 * a.age, 0)} ms old · ${cmd}`;
    const act = row.querySelector(".act");
    // Latched: reset. Reset (or just started): the e-stop, and the operator's resume beside it.
    const want = !(info && info.estop) ? "" : a.mode === "estop" ? "reset"
      : a.mode === "awaiting_resume" ? "resume" : a.lost ? "clear" : "engage";
    if (act.dataset.want !== want) {
      act.dataset.want = want;
      const engage = `<button data-arm="${esc(a.arm)}" data-action="engage" class="estop">E-STOP</button>`;
      act.innerHTML = want === "reset" ? `<button data-arm="${esc(a.arm)}" data-action="reset" class="estop-reset">Reset e-stop…</button>`
                    : want === "resume" ? `${engage} <button data-arm="${esc(a.arm)}" data-action="resume" class="estop-reset">Resume…</button>`
                    : want === "clear" ? `${engage} <button data-arm="${esc(a.arm)}" data-action="clear" class="estop-reset">Clear the lost…</button>`
                    : want === "engage" ? engage : "";
    }
  });
}

function drawBeliefs(f) {
  const el = $("beliefs");
  if (!f.beliefs.length) return;
  const n = f.goals.length, W = 560, H = 110, BH = 54;
  const parts = [];
  f.beliefs.forEach((b) => {
    const hist = history[b.human] || [];
    const t1 = f.cell_time != null ? f.cell_time : b.stamp, t0 = t1 - CHART_SECONDS;
    // Lines for the goals that mattered since the page loaded its history (at most 8), so many
    // goals stay readable; the peaks are kept as points arrive, not recomputed each frame.
    let peak = peaks[b.human];
    if (!peak || peak.length !== n) {
      peak = peaks[b.human] = new Float64Array(n);
      hist.forEach((pt) => pt.p.forEach((p, i) => { if (p > peak[i]) peak[i] = p; }));
    }
    b.p.forEach((p, i) => { if (p > peak[i]) peak[i] = p; });
    const shown = [...peak.keys()].sort((i, j) => peak[j] - peak[i]).slice(0, CHART_LINES).filter((i) => peak[i] > 0.02);
    const recent = hist.filter((pt) => pt.t >= t0 && pt.p.length === n);
    const lines = shown.map((i) => {
      const pts = recent
        .map((pt) => `${((pt.t - t0) / CHART_SECONDS * W).toFixed(1)},${(H - pt.p[i] * H).toFixed(1)}`).join(" ");
      return `<polyline class="line" data-goal="${esc(f.goals[i].id)}" points="${pts}" fill="none" stroke="${goalColor(i, n)}" stroke-width="1.6"/>`;
    }).join("");
    const grid = [0.25, 0.5, 0.75].map((y) => `<line x1="0" x2="${W}" y1="${H - y * H}" y2="${H - y * H}" stroke="#eef0f3"/>`).join("");
    const bw = W / Math.max(n, 1);
    // Up to 32 goals a bar each, coloured as its line; past that one path of them all (one element
    // instead of hundreds, and colours that could not be told apart anyway).
    const bars = n <= 32 ? b.p.map((p, i) => {
      const h = p * (BH - 14);
      const label = n <= 16 ? `<text x="${(i + 0.5) * bw}" y="${BH - 2}" font-size="10" text-anchor="middle" fill="#5c6675">${esc(f.goals[i].id)}</text>` : "";
      const title = n <= 16 ? `<title>${esc(f.goals[i].id)} ${fix(p, 3)}</title>` : "";
      return `<rect class="bar" data-human="${esc(b.human)}" data-goal="${esc(f.goals[i].id)}" data-p="${p}" x="${i * bw + bw * 0.1}" y="${BH - 14 - h}" width="${Math.max(bw * 0.8, 0.5)}" height="${h}" fill="${goalColor(i, n)}">${title}</rect>${label}`;
    }).join("") : `<path class="bars" data-human="${esc(b.human)}" fill="#3a6fb0" d="${b.p.map((p, i) => p > 0 ? `M${(i * bw).toFixed(1)} ${(BH - 14).toFixed(1)}v${(-p * (BH - 14)).toFixed(1)}h${Math.max(bw * 0.9, 0.5).toFixed(1)}v${(p * (BH - 14)).toFixed(1)}z` : "").join("")}"/>`;
    const top = b.top.map(([g, p]) => `${esc(g)} ${fix(p, 2)}`).join(", ");
    parts.push(`<div class="person" data-human="${esc(b.human)}"><h3>${esc(b.human)} <span class="muted">· ${b.open} goals open · most likely ${top} · ${fix(1000 * b.age, 0)} ms old</span></h3>
      <svg class="chart" viewBox="0 0 ${W} ${H}" preserveAspectRatio="none" style="height:${H}px;border:1px solid #eef0f3">${grid}${lines}</svg>
      <svg class="bars" viewBox="0 0 ${W} ${BH}" preserveAspectRatio="none" style="height:${BH}px">${bars}</svg></div>`);
  });
  el.innerHTML = parts.join("");
}

function drawEvents(f) {
  const W = 600, H = 50, span = 60;
  const t1 = f.cell_time != null ? f.cell_time : f.t, t0 = t1 - span;
  const ticks = f.events.filter((e) => e.t >= t0).map((e) => {
    const x = ((e.t - t0) / span) * W;
    return `<line x1="${x}" x2="${x}" y1="8" y2="${H - 14}" stroke="${EVENT_COLOR[e.kind] || "#888"}" stroke-width="${e.kind.startsWith("trial") ? 3 : 2}"><title>${esc(e.text)}</title></line>`;
  });
  const axis = [0, 15, 30, 45, 60].map((s) => `<text x="${(s / span) * W}" y="${H - 2}" font-size="10" fill="#6b7585" text-anchor="${s === 0 ? "start" : s === 60 ? "end" : "middle"}">${s === 60 ? "now" : "−" + (60 - s) + " s"}</text>`);
  $("timeline").innerHTML = `<rect width="${W}" height="${H - 14}" y="4" fill="#fbfcfd" stroke="#eef0f3"/>${ticks.join("")}${axis.join("")}`;
  $("events-list").innerHTML = f.events.slice(-40).reverse().map((e) =>
    `<div class="event" data-kind="${e.kind}"><span class="t">−${fix(t1 - e.t, 1)} s</span><i style="display:inline-block;width:8px;height:8px;background:${EVENT_COLOR[e.kind]};margin-right:6px"></i>${esc(e.text)}</div>`).join("") ||
    `<div class="muted">no task events yet</div>`;
}

function drawHealth(f) {
  const svc = f.services.map((s) => `<tr><td>${esc(s.service)}</td><td>${esc(s.instance)}</td><td><span class="badge ${s.alive ? "ok" : "bad"}">${s.alive ? "alive" : "gone"}</span></td><td class="num">${fix(f.t - s.since, 1)} s</td></tr>`).join("");
  const streams = f.streams.slice(0, 40).map((s) => {
    // Events, goal sets and e-stops come when something happens; every other stream is periodic.
    const sporadic = /^(task\/events|scene\/goals|robot\/[^/]+\/estop)$/.test(s.key);
    const stale = !sporadic && (s.age == null || s.age > 1);
    return `<tr><td>${esc(s.key)}</td><td class="num">${fix(s.rate, 1)} /s</td><td class="num"><span class="${stale ? "badge warn" : ""}">${s.age == null ? "never" : fix(1000 * s.age, 0) + " ms"}</span></td><td class="num">${s.count}</td><td class="num">${s.refused ? `<span class="badge bad" title="${esc(s.last_error || "")}">${s.refused}</span>` : 0}</td></tr>`;
  }).join("");
  const more = f.streams.length > 40 ? `<div class="muted">and ${f.streams.length - 40} more streams</div>` : "";
  $("health").innerHTML = `<table><tr><th>service</th><th>instance</th><th></th><th class="num">for</th></tr>${svc || `<tr><td colspan="4" class="muted">no service seen</td></tr>`}</table>
    <table style="margin-top:8px"><tr><th>stream</th><th class="num">rate</th><th class="num">age</th><th class="num">samples</th><th class="num">refused</th></tr>${streams}</table>${more}
    <div class="muted" style="margin-top:4px">refused ${f.refused} · dropped before the view ${f.dropped}</div>`;
}

function drawHeader(f) {
  const bus = $("bus");
  const since = fix(f.t - f.bus.since, 1);
  bus.textContent = f.bus.connected ? "connected" : `lost ${since} s ago`;
  bus.className = "badge " + (f.bus.connected ? "ok" : "bad");
  const latched = f.arms.filter((a) => a.mode === "estop").map((a) => a.arm);
  const waiting = f.arms.filter((a) => a.mode === "awaiting_resume").map((a) => a.arm);
  const banner = $("banner");
  if (!f.bus.connected) {
    banner.textContent = `The bus is gone (${since} s): reconnecting by itself. What you see is as of then.`;
    banner.className = "show bad";
  } else if (latched.length) {
    banner.textContent = `E-STOP LATCHED on ${latched.join(", ")}`;
    banner.className = "show bad";
  } else if (waiting.length) {
    banner.textContent = `Reset, waiting for the operator's resume: ${waiting.join(", ")}`;
    banner.className = "show";
  } else banner.className = "";
  const parts = [];
  if (f.clock_rate != null) parts.push(`cell time ${fix(f.cell_time, 1)} s (×${fix(f.clock_rate, 0)})`);
  if (f.trial_time != null) parts.push(`trial ${fix(f.trial_time, 1)} s`);
  $("clock").textContent = parts.join(" · ");
  if (f.playback) {
    const p = f.playback, scrub = $("scrub");
    scrub.max = p.duration;
    if (!scrubbing) scrub.value = p.t;
    $("ptime").textContent = `${fix(p.t, 1)} / ${fix(p.duration, 1)} s`;
    $("play").textContent = p.playing ? "pause" : "play";
  }
}

function render(f) {
  performance.mark("hrc-render-start");
  const goals = f.goals.map((g) => g.id).join(",");
  if (goals !== goalKey || !bounds) {
    bounds = computeBounds(f.goals);
    boxSize = computeBoxSize(f.goals);
    // A new table: the history is of goals that are not there (the server cleared its own).
    if (goalKey) history = {};
    goalKey = goals;
    peaks = {};
  }
  // Append the newest history points.
  f.beliefs.forEach((b) => {
    const h = history[b.human] || (history[b.human] = []);
    b.chart.forEach((pt) => { if (!h.length || pt.t > h[h.length - 1].t) h.push(pt); });
    while (h.length && h[0].t < b.stamp - CHART_SECONDS - 1) h.shift();
  });
  // Each part timed too (Performance API measures `hrc-<part>`), so a slow page says where.
  const part = (name, draw) => { const t0 = performance.now(); draw(); window.hrc.partMs[name] = (window.hrc.partMs[name] || 0) + performance.now() - t0; };
  part("top", () => drawView($("top"), topXY, 600, 420, f, "top"));
  part("side", () => drawView($("side"), sideXY, 600, 260, f, "side"));
  part("arms", () => drawArms(f));
  part("beliefs", () => drawBeliefs(f));
  part("events", () => drawEvents(f));
  part("health", () => drawHealth(f));
  part("header", () => drawHeader(f));
  const m = performance.measure("hrc-render", "hrc-render-start");
  window.hrc.renderMs.push(m.duration);
  if (window.hrc.renderMs.length > 2000) window.hrc.renderMs.shift();
  if (performance.getEntriesByName("hrc-render").length > 2000) performance.clearMeasures("hrc-render");
  window.hrc.last = f;
}

// One render per animation frame at most: frames that come faster replace the one waiting.
let pending = null;
function schedule(f) {
  if (!pending) requestAnimationFrame(() => { const f = pending; pending = null; try { render(f); } catch (e) { window.hrc.errors++; console.error(e); } });
  pending = f;
}

function connect() {
  const link = $("link");
  const es = new EventSource("/events");
  es.addEventListener("open", () => { link.textContent = "connected"; link.className = "badge ok"; });
  es.addEventListener("error", () => {
    link.textContent = "reconnecting"; link.className = "badge bad";
    // A refusal (503: as many pages as the view serves are open) closes the stream for good, where
    // a lost connection is retried by the browser: ask again, as the server's Retry-After says.
    if (es.readyState === EventSource.CLOSED) { link.textContent = "view full, retrying"; setTimeout(connect, 5000); }
  });
  es.addEventListener("snapshot", (e) => {
    const s = JSON.parse(e.data);
    history = s.history || {};
    peaks = {};
    window.hrc.snapshots++;
    schedule(s);
  });
  es.addEventListener("frame", (e) => { window.hrc.frames++; schedule(JSON.parse(e.data)); });
}

// The e-stop: a confirmation to engage, to reset, and to resume.
function ask(text, yes, token) {
  return new Promise((resolve) => {
    const d = $("confirm");
    $("confirm-text").textContent = text;
    $("confirm-yes").textContent = yes;
    $("confirm-token-row").hidden = !token;
    $("confirm-token").value = "";
    const done = (v) => { d.close(); $("confirm-yes").onclick = $("confirm-no").onclick = null; resolve(v); };
    $("confirm-yes").onclick = () => done(true);
    $("confirm-no").onclick = () => done(false);
    d.showModal();
  });
}
async function estop(arm, action) {
  const ok = action === "engage"
    ? await ask(`Engage the e-stop on ${arm}? The arm stops at once and stays stopped until it is reset.`, "Engage e-stop")
    : action === "reset"
    ? await ask(`Reset the e-stop on ${arm}? The arm stays where it is, and holds, until you resume it.`, "Reset e-stop", true)
    : action === "clear"
    ? await ask(`Clear the people ${arm}'s monitor has lost? Only once you have seen that nobody is within the arm's reach: the arm moves again beside where they were.`, "Clear", true)
    : await ask(`Resume ${arm}? It follows the planner again from its next command.`, "Resume", true);
  if (!ok) return;
  // Engaging is one click; a reset or a resume carries the operator's token.
  const token = action === "engage" ? undefined : $("confirm-token").value;
  const r = await fetch("/api/estop", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ arm, action, confirm: true, token }) });
  if (!r.ok) alert(`e-stop not sent: ${await r.text()}`);
}
$("arms").addEventListener("click", (e) => {
  const b = e.target.closest("button[data-action]");
  if (b) estop(b.dataset.arm, b.dataset.action);
});

// Playback of a recording.
let scrubbing = false;
async function control(body) {
  await fetch("/api/playback", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
}
// One seek in flight, then the newest asked for: a drag never queues stale seeks behind it.
let seekTo = null, seeking = false;
async function seek(t) {
  seekTo = t;
  if (seeking) return;
  seeking = true;
  while (seekTo != null) { const next = seekTo; seekTo = null; await control({ seek: next }); }
  seeking = false;
}
$("scrub").addEventListener("input", (e) => { scrubbing = true; seek(Number(e.target.value)); });
$("scrub").addEventListener("change", () => { scrubbing = false; });
$("play").addEventListener("click", () => {
  const playing = window.hrc.last && window.hrc.last.playback && window.hrc.last.playback.playing;
  control(playing ? { pause: true } : { play: Number($("speed").value) });
});
$("speed").addEventListener("change", () => {
  if (window.hrc.last && window.hrc.last.playback && window.hrc.last.playback.playing) control({ play: Number($("speed").value) });
});

fetch("/info").then((r) => r.json()).then((i) => {
  info = window.hrc.info = i;
  $("source").textContent = `${i.cell} · ${i.recording ? "recording " : ""}${i.source}`;
  if (i.recording) $("player").className = "show";
  connect();
});
