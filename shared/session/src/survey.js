// The participant's survey: every answer is kept on the server as it is tapped, so a reload or
// a dropped tablet loses nothing; it cannot be submitted until every item is answered.
"use strict";

const $ = (id) => document.getElementById(id);
let current = null; // { participant, position, items, answers }

function key(s) { return s ? `${s.participant}-${s.position}` : null; }

function render(s) {
  current = s;
  $("trial").textContent = s.trial;
  const box = $("items");
  box.replaceChildren();
  for (const item of s.items) {
    const div = document.createElement("div");
    div.className = "item";
    const p = document.createElement("p");
    p.textContent = item.text;
    div.append(p);
    const scale = document.createElement("div");
    scale.className = "scale";
    scale.setAttribute("role", "radiogroup");
    if (s.labels) {
      const lo = document.createElement("span"); lo.className = "end"; lo.textContent = s.labels[0]; scale.append(lo);
    }
    for (let v = s.scale[0]; v <= s.scale[1]; v++) {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = String(v);
      b.dataset.item = item.id;
      b.dataset.value = String(v);
      b.setAttribute("role", "radio");
      b.addEventListener("click", () => choose(item.id, v));
      scale.append(b);
    }
    if (s.labels) {
      const hi = document.createElement("span"); hi.className = "end"; hi.textContent = s.labels[1]; scale.append(hi);
    }
    div.append(scale);
    box.append(div);
  }
  mark();
}

function mark() {
  for (const b of document.querySelectorAll(".scale button")) {
    const chosen = current.answers[b.dataset.item] === Number(b.dataset.value);
    b.classList.toggle("chosen", chosen);
    b.setAttribute("aria-checked", chosen ? "true" : "false");
  }
  const left = current.items.filter((i) => !(i.id in current.answers)).length;
  $("remaining").textContent = left ? `${left} still to answer` : "All answered.";
  $("submit").disabled = left > 0;
}

async function choose(item, value) {
  const s = current;
  const r = await fetch("/api/answer", {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ participant: s.participant, position: s.position, item, value }),
  });
  if (!r.ok) { $("error").textContent = await r.text(); return; }
  $("error").textContent = "";
  s.answers[item] = value;
  mark();
}

$("form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const s = current;
  const r = await fetch("/api/submit", {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ participant: s.participant, position: s.position }),
  });
  if (!r.ok) { $("error").textContent = await r.text(); return; }
  $("form").hidden = true;
  $("thanks").hidden = false;
  current = null;
});

async function poll() {
  let s;
  try {
    const r = await fetch("/api/survey", { cache: "no-store" });
    if (!r.ok) return;
    s = await r.json();
  } catch (e) { return; }
  if (!s.open) {
    $("form").hidden = true;
    if (current) current = null;
    if ($("thanks").hidden) $("wait").hidden = false;
    return;
  }
  if (key(s) !== key(current)) {
    $("thanks").hidden = true;
    $("wait").hidden = true;
    $("form").hidden = false;
    render(s);
  }
}

poll();
setInterval(poll, 1000);
