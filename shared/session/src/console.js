// The experimenter's console: the state from /api/state every second, and the actions.
"use strict";

const $ = (id) => document.getElementById(id);

function showError(text) {
  const e = $("error");
  e.textContent = text;
  e.classList.toggle("show", !!text);
}

async function post(path, body) {
  const r = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body || {}),
  });
  const text = await r.text();
  if (!r.ok) {
    showError(text || r.statusText);
    throw new Error(text);
  }
  showError("");
  await refresh();
  return text ? JSON.parse(text) : null;
}

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "class") e.className = v;
    else if (k.startsWith("data-")) e.setAttribute(k, v);
    else e[k] = v;
  }
  for (const c of children) e.append(c);
  return e;
}

function trialCell(p, t, running) {
  const td = el("td", {});
  td.append(el("div", {}, t.algorithm));
  td.append(el("span", { class: "badge " + t.status, "data-status": `${p.code}-${t.position + 1}` }, t.status));
  if (t.status === "done" || t.status === "stopped") {
    td.append(" ", el("span", { class: "small" }, t.surveyed ? "surveyed" : "survey open"));
    if (t.completed === false) td.append(el("div", { class: "small" }, "not completed"));
  }
  if (t.attempts > 1) td.append(el("div", { class: "small" }, `attempt ${t.attempts}`));
  if (t.error) td.append(el("div", { class: "small" }, t.error));
  const ready = ["pending", "interrupted", "failed"].includes(t.status) && !p.excluded && !running &&
    p.trials.slice(0, t.position).every((b) => (b.status === "done" || b.status === "stopped") && b.surveyed);
  if (ready) {
    const b = el("button", { type: "button", "data-start": `${p.code}-${t.position + 1}` }, "Start");
    b.addEventListener("click", () => post("/api/start", { participant: p.id, position: t.position }).catch(() => {}));
    td.append(el("div", {}, b));
  }
  return td;
}

async function refresh() {
  let s;
  try {
    const r = await fetch("/api/state", { cache: "no-store" });
    if (!r.ok) throw new Error(await r.text());
    s = await r.json();
  } catch (e) {
    showError("the session server does not answer: " + e.message);
    return;
  }
  $("study").textContent = s.study ? `${s.study.name} · scene ${s.study.scene_name} · ${s.study.design}` : "no study";
  $("next-order").textContent = s.next_order.join(" → ");
  if (s.view_url) { $("view").href = s.view_url; $("view").hidden = false; }
  const body = $("participants");
  body.replaceChildren();
  for (const p of s.participants) {
    const tr = el("tr", { class: p.excluded ? "excluded" : "" });
    tr.append(el("td", {}, String(p.number)), el("td", {}, p.code));
    for (const t of p.trials) tr.append(trialCell(p, t, s.running));
    const actions = el("td", {});
    if (p.excluded) {
      actions.append(el("span", { class: "small" }, "excluded: " + p.excluded));
    } else {
      const b = el("button", { type: "button", "data-exclude": p.code }, "Exclude…");
      b.addEventListener("click", () => {
        const reason = prompt(`Why is ${p.code} excluded (non-compliance)?`);
        if (reason) post("/api/exclude", { participant: p.id, reason }).catch(() => {});
      });
      actions.append(b);
    }
    tr.append(actions);
    body.append(tr);
  }
  const running = $("running");
  running.replaceChildren();
  if (s.running) {
    const [pid, pos] = s.running;
    const p = s.participants.find((x) => x.id === pid);
    const b = el("button", { type: "button", class: "stop", id: "stop" }, "Stop the trial");
    b.addEventListener("click", () => post("/api/stop").catch(() => {}));
    running.append(`Running: ${p ? p.code : pid}, trial ${pos + 1}. `, b);
  }
  const log = $("log");
  log.replaceChildren(...s.log.slice().reverse().map(([at, what]) =>
    el("div", {}, `${new Date(at * 1000).toLocaleTimeString()}  ${what}`)));
}

$("register").addEventListener("submit", (ev) => {
  ev.preventDefault();
  post("/api/participants", { code: $("code").value, consent: $("consent").checked })
    .then(() => { $("code").value = ""; $("consent").checked = false; })
    .catch(() => {});
});

refresh();
setInterval(refresh, 1000);
