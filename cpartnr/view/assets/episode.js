"use strict";
// The episode view: every text goes into the page as textContent, never as markup.
(function () {
  const D = JSON.parse(document.getElementById("data").textContent);
  const { el, sv } = cpartnrPlan;
  const COLORS = { agent_0: "var(--robot)", agent_1: "var(--human)" };
  const SHORT = { agent_0: "R", agent_1: "H" };
  const MSG_SHOWN = 120; // steps a message stays drawn after its send instant
  const TRAIL = 400; // steps of path drawn behind each agent
  const REASONS = { delivered: "delivered", out_of_range: "out of range",
    partner_done: "partner done", lost: "lost", empty: "empty message" };

  function name(agent) { return (D.names[agent] || agent) + " (" + agent + ")"; }

  // --- geometry over time ------------------------------------------------------------
  function posAt(frames, t) {
    if (t <= frames[0][0]) return [frames[0][1], frames[0][2]];
    let lo = 0, hi = frames.length - 1;
    if (t >= frames[hi][0]) return [frames[hi][1], frames[hi][2]];
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (frames[mid][0] <= t) lo = mid; else hi = mid; }
    const a = frames[lo], b = frames[hi], span = b[0] - a[0];
    const u = span === 0 ? 0 : (t - a[0]) / span;
    return [a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2])];
  }
  function whereAt(changes, t) {
    let w = changes[0][1];
    for (const c of changes) { if (c[0] <= t) w = c[1]; else break; }
    return w;
  }

  const FURN_EM = 0.26;  // the furniture labels' font size (view.css .furnlabel)
  const LABEL_EM = 0.68;  // an upper bound of a character's advance, in ems
  const ROOM_EM = 0.8;  // the same for the room names' bold face
  const furniture = {};
  for (const f of D.scene.furniture) furniture[f[0]] = f;
  const rooms = D.scene.rooms;
  const viewBox = cpartnrPlan.viewBox(rooms);
  const maxEnd = Math.max(1, ...D.conditions.map(c => c.end));

  // --- the static house ----------------------------------------------------------------
  function drawHouse(svg) {
    const g = sv("g");
    for (const rect of cpartnrPlan.roomRects(rooms)) g.appendChild(rect);
    for (const d of D.scene.doors) {
      g.appendChild(cpartnrPlan.doorLine(d, rooms));
      g.appendChild(sv("circle", { cx: d[0], cy: d[1], r: 0.07, class: "doordot" }));
    }
    // Labels never overlap: each takes the first free spot of a few around its anchor
    // (boxes estimated from the text's length, wider than any glyph run); one with no free
    // spot is drawn smaller, else left to its tooltip.
    const taken = [];
    const free = b => !taken.some(t => b[0] < t[2] && t[0] < b[2] && b[1] < t[3] && t[1] < b[3]);
    const textBox = (x, base, text, size, em = LABEL_EM) => [x, base - 1.0 * size, x + em * size * text.length, base + 0.3 * size];
    for (const r of rooms) {
      const { label, size } = cpartnrPlan.roomLabel(r);
      g.appendChild(label);
      taken.push(textBox(r[2] + 0.15, r[3] + 0.15 + size, r[0], size, ROOM_EM));
    }
    const s = 0.34;
    const shown = D.scene.furniture.filter(f => !f[4]);
    for (const f of shown) {
      const box = sv("rect", { x: f[2] - s / 2, y: f[3] - s / 2, width: s, height: s, rx: 0.05, class: "furn" });
      box.appendChild(sv("title", {}, f[0] + " (" + f[1] + ")"));
      g.appendChild(box);
      taken.push([f[2] - s / 2, f[3] - s / 2, f[2] + s / 2, f[3] + s / 2]);
    }
    for (const f of shown) {
      const spot = labelSpot(f, s, free, textBox);
      if (spot === null) continue;
      const label = sv("text", { x: spot[0].toFixed(3), y: spot[1].toFixed(3), class: "furnlabel" }, f[0]);
      if (spot[2] !== FURN_EM) label.style.fontSize = spot[2].toFixed(3) + "px";
      g.appendChild(label);
      taken.push(textBox(spot[0], spot[1], f[0], spot[2]));
    }
    svg.appendChild(g);
  }

  // The first free spot of a furniture label: right, left, above, below its box, then the
  // same a line up or down; at the full size, then smaller. [x, baseline, font size] or null.
  function labelSpot(f, s, free, textBox) {
    for (const size of [FURN_EM, 0.8 * FURN_EM, 0.62 * FURN_EM]) {
      const w = LABEL_EM * size * f[0].length, line = 1.3 * size, mid = f[3] + 0.35 * size;
      const spots = [
        [f[2] + s / 2 + 0.05, mid], [f[2] - s / 2 - 0.05 - w, mid],
        [f[2] - w / 2, f[3] - s / 2 - 0.3 * size - 0.03], [f[2] - w / 2, f[3] + s / 2 + size + 0.03],
      ];
      for (const k of [1, -1, 2, -2]) {
        spots.push([f[2] + s / 2 + 0.05, mid + k * line], [f[2] - s / 2 - 0.05 - w, mid + k * line]);
      }
      for (const [x, base] of spots) if (free(textBox(x, base, f[0], size))) return [x, base, size];
    }
    return null;
  }

  // --- one condition's panel -----------------------------------------------------------
  function outcomeChips(c) {
    const h = el("span");
    const o = c.outcome || {};
    h.appendChild(el("span", { class: "chip " + (o.success ? "ok" : "fail") }, o.success ? "success" : "failure"));
    if (o.percent_complete !== undefined && o.percent_complete !== null)
      h.appendChild(el("span", { class: "chip" }, Math.round(o.percent_complete * 100) + "% complete"));
    h.appendChild(el("span", { class: "chip" }, (o.sim_steps ?? c.end) + " sim steps" + (o.truncated ? " (truncated)" : "")));
    if (D.episode.oracle_steps) h.appendChild(el("span", { class: "chip" }, "oracle " + D.episode.oracle_steps));
    const sent = c.messages.length, failed = c.messages.filter(m => !m.ok).length;
    h.appendChild(el("span", { class: "chip" }, sent + " messages, " + failed + " failed"));
    if (c.agents) h.appendChild(el("span", { class: "chip" }, "agents: " + c.agents));
    if (c.motion === 0) {
      // A log written before event log version 2 has no walks: nothing to draw them from.
      h.appendChild(el("span", { class: "chip fail", "data-no-motion": "1",
        title: "This log has no motion events (event log version 1): the agents are drawn at their start points and the objects where they started." },
        "no motion events: agents at their starts"));
    }
    return h;
  }

  function Panel(c) {
    this.c = c;
    const root = el("section", { class: "panel", "data-condition": c.condition });
    const h2 = el("h2");
    h2.appendChild(el("span", { class: "cond" }, c.condition));
    h2.appendChild(outcomeChips(c));
    root.appendChild(h2);
    const svg = sv("svg", { class: "plan", viewBox: viewBox, role: "img" });
    svg.appendChild(sv("title", {}, "Floor plan of " + D.scene.id + " under " + c.condition));
    drawHouse(svg);
    this.msgLayer = sv("g", { class: "messages" });
    svg.appendChild(this.msgLayer);
    this.objLayer = sv("g", { class: "objects" });
    svg.appendChild(this.objLayer);
    this.objs = {};
    for (const o in c.objects) {
      const g = sv("g", { class: "object", "data-object": o });
      const dot = sv("rect", { width: 0.2, height: 0.2, x: -0.1, y: -0.1, class: "obj",
        transform: "rotate(45)" });
      dot.appendChild(sv("title", {}, o + " (" + (D.types[o] || "object") + ")"));
      g.appendChild(dot);
      g.appendChild(sv("text", { x: 0.16, y: 0.08, class: "objlabel" }, o));
      this.objLayer.appendChild(g);
      this.objs[o] = g;
    }
    this.agents = {};
    for (const a in c.traj) {
      const trail = sv("polyline", { class: "trail", stroke: COLORS[a] || "#333", "data-agent": a });
      svg.appendChild(trail);
      const circle = sv("circle", { r: 0.3, class: "agent agent-" + a, fill: COLORS[a] || "#333", "data-agent": a });
      circle.appendChild(sv("title", {}, name(a)));
      svg.appendChild(circle);
      const label = sv("text", { class: "agentlabel" }, SHORT[a] || a);
      svg.appendChild(label);
      this.agents[a] = { circle, label, trail };
    }
    root.appendChild(svg);
    this.card = el("div", { class: "msgcard" });
    root.appendChild(this.card);
    root.appendChild(this.axis());
    root.appendChild(this.transcripts());
    this.root = root;
  }

  Panel.prototype.axis = function () {
    const c = this.c, box = el("div", { class: "axis" });
    this.cursors = [];
    const pct = s => (100 * s / maxEnd) + "%";
    const row = (label, title) => {
      const r = el("div", { class: "row" });
      const lab = el("div", { class: "lab", title: title || label }, label);
      const track = el("div", { class: "track" });
      const cur = el("div", { class: "cursor" });
      track.appendChild(cur);
      this.cursors.push(cur);
      r.appendChild(lab); r.appendChild(track); box.appendChild(r);
      return [track, lab];
    };
    for (const a in c.transcript) {
      const [track] = row("actions of " + (D.names[a] || a));
      let open = null;
      for (const e of c.transcript[a]) {
        if (e.k === "act") open = e;
        if (e.k === "end" && open) {
          const bar = el("div", { class: "act", title: "step " + open.s + "-" + e.s + ": " + open.a });
          bar.style.left = pct(open.s);
          bar.style.width = "max(2px, " + (100 * (e.s - open.s) / maxEnd) + "%)";
          bar.style.background = e.ok ? COLORS[a] : "var(--fail)";
          bar.addEventListener("click", () => setStep(open.s));
          track.appendChild(bar);
          open = null;
        }
      }
    }
    const [mtrack] = row("messages");
    for (const m of c.messages) {
      const t = el("div", { class: "tick", title: "step " + m.s + ", " + (D.names[m.from] || m.from) + ": " + m.t });
      t.style.left = pct(m.s);
      t.style.background = m.ok ? "var(--ok)" : "var(--fail)";
      t.addEventListener("click", () => setStep(m.s));
      mtrack.appendChild(t);
    }
    const done = {};
    for (const p of c.props) done[p[1]] = p;
    this.propLabels = [];
    D.propositions.forEach((text, i) => {
      const [track, lab] = row("P" + i + ": " + text, text);
      const p = done[i];
      if (p) {
        const dot = el("div", { class: "dot", title: "P" + i + " true at step " + p[0] + (p[2] ? " by " + p[2] : "") });
        dot.style.left = pct(p[0]);
        dot.addEventListener("click", () => setStep(p[0]));
        track.appendChild(dot);
      }
      this.propLabels.push([lab, p ? p[0] : null]);
    });
    return box;
  };

  function entryBody(e, agent, prompts) {
    const kinds = { obs: ["observation", "obs"], llm: ["thought", "think"], act: ["action", "act"],
      end: ["result", "end " + (e.ok ? "ok" : "bad")], msg: ["message", "msg"],
      recv: ["received", "obs"], done: ["done", "obs"], woken: ["woken", "obs"] };
    const [label, cls] = kinds[e.k] || [e.k, "obs"];
    const div = el("div", { class: "entry " + cls, "data-step": e.s });
    div.appendChild(el("span", { class: "s" }, e.s));
    div.appendChild(el("span", { class: "k" }, label));
    let text = "";
    if (e.k === "obs") text = e.t || "(start)";
    else if (e.k === "llm") text = e.th || "(no thought)";
    else if (e.k === "act") text = e.a + "  (" + e.d + " steps planned)";
    else if (e.k === "end") text = e.r;
    else if (e.k === "msg") text = "\u201c" + e.t + "\u201d";
    else if (e.k === "recv") text = "from " + (D.names[e.from] || e.from) + ": \u201c" + e.t + "\u201d";
    else if (e.k === "done") text = e.why;
    div.appendChild(el("span", { class: "body" }, text));
    if (e.k === "msg") {
      div.appendChild(el("span", { class: "fbline" }, "feedback: " + e.f + " [" + (REASONS[e.why] || e.why) + "]"));
    }
    if (e.k === "llm") {
      const det = el("details");
      det.appendChild(el("summary", {}, "prompt and raw answer \u00b7 " + e.pt + " + " + e.ct + " tokens \u00b7 " + e.lat.toFixed(2) + " s"));
      det.addEventListener("toggle", () => {
        if (!det.open || det.dataset.filled) return;
        det.dataset.filled = "1";
        det.appendChild(el("div", { class: "s" }, "prompt"));
        det.appendChild(el("pre", {}, prompts.text(e)));
        det.appendChild(el("div", { class: "s" }, "raw answer"));
        det.appendChild(el("pre", {}, e.o));
      });
      det.addEventListener("click", ev => ev.stopPropagation());
      div.appendChild(det);
    }
    return div;
  }

  function Prompts(entries) {
    // Prompts are stored as [kept prefix length, suffix] against the previous one.
    const calls = entries.filter(e => e.k === "llm");
    const cache = new Map();
    this.text = function (e) {
      const i = calls.indexOf(e);
      let j = i;
      while (j > 0 && !cache.has(calls[j - 1]) && calls[j].p[0] > 0) j--;
      let prev = j > 0 ? (cache.get(calls[j - 1]) || "") : "";
      for (let k = j; k <= i; k++) {
        prev = prev.slice(0, calls[k].p[0]) + calls[k].p[1];
        cache.set(calls[k], prev);
      }
      return prev;
    };
  }

  Panel.prototype.transcripts = function () {
    const wrap = el("div", { class: "transcripts" });
    this.entries = [];
    for (const a in this.c.transcript) {
      const box = el("div", { class: "transcript", "data-agent": a });
      const head = el("h3", {}, "Transcript of " + name(a));
      head.style.color = COLORS[a];
      box.appendChild(head);
      const prompts = new Prompts(this.c.transcript[a]);
      for (const e of this.c.transcript[a]) {
        const div = entryBody(e, a, prompts);
        div.addEventListener("click", () => setStep(e.s));
        box.appendChild(div);
        this.entries.push([div, e.s, box]);
      }
      wrap.appendChild(box);
    }
    return wrap;
  };

  Panel.prototype.objectPoint = function (o, t, agentPos) {
    const w = whereAt(this.c.objects[o], t);
    if (agentPos[w]) return [agentPos[w][0] + 0.32, agentPos[w][1] - 0.32, true];
    const f = furniture[w];
    return f ? [f[2], f[3], false] : null;
  };

  Panel.prototype.update = function (t) {
    const c = this.c, agentPos = {};
    for (const a in c.traj) {
      const p = posAt(c.traj[a], t);
      agentPos[a] = p;
      const ag = this.agents[a];
      ag.circle.setAttribute("cx", p[0].toFixed(3)); ag.circle.setAttribute("cy", p[1].toFixed(3));
      ag.label.setAttribute("x", p[0].toFixed(3)); ag.label.setAttribute("y", p[1].toFixed(3));
      const pts = [];
      for (const f of c.traj[a]) {
        if (f[0] > t) break;
        if (f[0] >= t - TRAIL) pts.push(f[1] + "," + f[2]);
      }
      const from = posAt(c.traj[a], Math.max(0, t - TRAIL));
      pts.unshift(from[0] + "," + from[1]);
      pts.push(p[0] + "," + p[1]);
      ag.trail.setAttribute("points", pts.join(" "));
    }
    const stacks = {};
    for (const o in this.objs) {
      const q = this.objectPoint(o, t, agentPos);
      if (!q) continue;
      const key = q[0].toFixed(2) + "," + q[1].toFixed(2);
      const k = stacks[key] = (stacks[key] || 0) + 1;
      const dy = q[2] ? 0 : 0.3 + 0.28 * (k - 1);
      this.objs[o].setAttribute("transform", "translate(" + (q[0] + (q[2] ? 0 : 0.22)).toFixed(3) + "," + (q[1] - 0.1 + dy).toFixed(3) + ")");
      this.objs[o].setAttribute("data-held", q[2] ? "1" : "0");
    }
    this.drawMessages(t);
    for (const cur of this.cursors) cur.style.left = (100 * t / maxEnd) + "%";
    for (const [lab, s] of this.propLabels) lab.classList.toggle("pending", s === null || s > t);
    let firstNow = {};
    for (const [div, s, box] of this.entries) {
      div.classList.toggle("future", s > t);
      div.classList.remove("now");
      if (s <= t) firstNow[box.dataset.agent] = [div, box];
    }
    for (const a in firstNow) firstNow[a][0].classList.add("now");
    this.lastNow = firstNow;
  };

  Panel.prototype.scrollToNow = function () {
    for (const a in this.lastNow || {}) {
      const [div, box] = this.lastNow[a];
      box.scrollTop = Math.max(0, div.offsetTop - box.clientHeight / 2);
    }
  };

  Panel.prototype.drawMessages = function (t) {
    while (this.msgLayer.firstChild) this.msgLayer.removeChild(this.msgLayer.firstChild);
    let latest = null;
    for (const m of this.c.messages) {
      if (m.s <= t) latest = m;
      if (m.s > t || t - m.s > MSG_SHOWN) continue;
      const from = posAt(this.c.traj[m.from], m.s);
      const colour = m.ok ? "var(--ok)" : "var(--fail)";
      if (D.range !== null && D.range > 0) {
        this.msgLayer.appendChild(sv("circle", { cx: from[0], cy: from[1], r: D.range, class: "range",
          fill: colour, stroke: colour }));
      }
      for (const to in m.to) {
        if (!this.c.traj[to]) continue;
        const p = posAt(this.c.traj[to], m.s);
        this.msgLayer.appendChild(sv("line", { x1: from[0], y1: from[1], x2: p[0], y2: p[1],
          class: "msgline", stroke: m.to[to][0] ? "var(--ok)" : "var(--fail)" }));
      }
    }
    const card = this.card;
    while (card.firstChild) card.removeChild(card.firstChild);
    card.className = "msgcard";
    if (!latest) { card.appendChild(el("span", { class: "none" }, "No message sent yet.")); return; }
    card.classList.add(latest.ok ? "ok" : "fail");
    const who = el("div");
    who.appendChild(el("span", { class: "who" }, name(latest.from)));
    const fates = Object.keys(latest.to).map(r => (D.names[r] || r) + ": " + (latest.to[r][0] ? "delivered at step " + latest.to[r][1] : "failed (" + (REASONS[latest.to[r][2]] || latest.to[r][2]) + ")"));
    who.appendChild(el("span", {}, " at step " + latest.s + " \u2014 " + (latest.ok ? "delivered" : "failed") + (fates.length ? " \u00b7 " + fates.join(", ") : "")));
    card.appendChild(who);
    card.appendChild(el("div", { class: "text" }, latest.t));
    card.appendChild(el("div", { class: "fb" }, "feedback to sender: " + latest.f));
  };

  // --- page ---------------------------------------------------------------------------
  const header = el("header", { class: "top" });
  const h1 = el("h1", {}, "Episode " + D.episode.id);
  header.appendChild(h1);
  if (D.index) {
    const back = el("a", { href: D.index }, "\u2190 all episodes of run " + D.run);
    header.insertBefore(back, h1);
  }
  const sub = el("div", { class: "sub" }, "run " + D.run + " \u00b7 scene " + D.episode.scene + " \u00b7 " + D.episode.categories.join(", ") + " \u00b7 range " + (D.range === null ? "unlimited" : D.range === 0 ? "same room" : D.range + " m") + " (" + D.metric + ")");
  header.appendChild(sub);
  header.appendChild(el("div", { class: "instr" }, D.episode.instruction));
  document.body.appendChild(header);

  const bar = el("div", { class: "bar" });
  const play = el("button", { id: "play", type: "button" }, "\u25b6 Play");
  const slider = el("input", { id: "slider", type: "range", min: "0", max: String(maxEnd), step: "1", value: "0" });
  const stepLabel = el("span", { class: "step", id: "steplabel" });
  const speed = el("select", { id: "speed", title: "sim steps per second" });
  for (const v of [25, 50, 100, 200, 400, 800]) speed.appendChild(el("option", { value: String(v) }, v + " steps/s"));
  speed.value = "100";
  bar.appendChild(play); bar.appendChild(slider); bar.appendChild(stepLabel); bar.appendChild(speed);
  const conds = el("span", { class: "conds" });
  bar.appendChild(conds);
  document.body.appendChild(bar);

  const legend = el("div", { class: "legend" });
  const item = (cls, colour, text) => {
    const s = el("span");
    const sw = el("span", { class: cls });
    if (cls === "ln") sw.style.borderColor = colour; else sw.style.background = colour;
    s.appendChild(sw); s.appendChild(document.createTextNode(text)); legend.appendChild(s);
  };
  item("sw", "var(--robot)", "robot (agent_0)");
  item("sw", "var(--human)", "human (agent_1)");
  item("sw", "var(--obj)", "object (beside its holder while held)");
  item("sq", "#fff", "furniture");
  item("ln", "var(--ok)", "message delivered / range");
  item("ln", "var(--fail)", "message failed");
  item("sw", "var(--ok)", "proposition becomes true");
  document.body.appendChild(legend);

  const main = el("main");
  document.body.appendChild(main);
  const panels = D.conditions.map(c => new Panel(c));
  const wanted = decodeURIComponent(location.hash.slice(1)).split(",").filter(Boolean);
  const shown = new Set(panels.filter(p => wanted.includes(p.c.condition)).map(p => p.c.condition));
  if (shown.size === 0) for (const p of panels.slice(0, D.show || 1)) shown.add(p.c.condition);
  for (const p of panels) {
    const lab = el("label");
    const box = el("input", { type: "checkbox", value: p.c.condition });
    box.checked = shown.has(p.c.condition);
    box.addEventListener("change", () => { if (box.checked) shown.add(p.c.condition); else shown.delete(p.c.condition); layout(); });
    lab.appendChild(box); lab.appendChild(document.createTextNode(" " + p.c.condition));
    if (panels.length > 1) conds.appendChild(lab);
  }
  function layout() {
    while (main.firstChild) main.removeChild(main.firstChild);
    const vis = panels.filter(p => shown.has(p.c.condition));
    main.style.gridTemplateColumns = "repeat(" + Math.max(1, vis.length) + ", minmax(0, 1fr))";
    for (const p of vis) main.appendChild(p.root);
    update();
  }
  let t = 0;
  function update() {
    stepLabel.textContent = "step " + Math.round(t) + " / " + maxEnd;
    for (const p of panels) if (shown.has(p.c.condition)) p.update(t);
  }
  function setStep(s) { t = Math.max(0, Math.min(maxEnd, s)); slider.value = String(Math.round(t)); update(); for (const p of panels) p.scrollToNow(); }
  slider.addEventListener("input", () => { t = Number(slider.value); update(); for (const p of panels) p.scrollToNow(); });
  let playing = false, last = 0;
  function tick(now) {
    if (!playing) return;
    const dt = last ? (now - last) / 1000 : 0;
    last = now;
    t = Math.min(maxEnd, t + dt * Number(speed.value));
    slider.value = String(Math.round(t));
    update();
    if (t >= maxEnd) { playing = false; play.textContent = "\u25b6 Play"; return; }
    requestAnimationFrame(tick);
  }
  play.addEventListener("click", () => {
    playing = !playing;
    play.textContent = playing ? "\u275a\u275a Pause" : "\u25b6 Play";
    if (playing) { if (t >= maxEnd) t = 0; last = 0; requestAnimationFrame(tick); }
  });
  layout();
  window.cpartnrView = { setStep: setStep, ready: true };
})();
