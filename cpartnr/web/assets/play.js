"use strict";
// The participant's page. Every text goes in with textContent, never as markup; the
// floor plan is built element by element. The session holds the state: this page only
// shows the screen the server pushes and sends back what the person chose.
(function () {
  const BOOT = JSON.parse(document.getElementById("boot").textContent);
  const { el, sv } = cpartnrPlan;
  const app = document.getElementById("app");
  const status = document.getElementById("status");
  let ws = null, screen = null, clickedAt = null, retry = 250, showLLM = false;
  window.cpartnrRoundTrips = [];

  function section(title, cls) {
    const s = el("section", { class: cls || "" });
    s.appendChild(el("h2", {}, title));
    return s;
  }
  function send(message) {
    if (!ws || ws.readyState !== 1 || !screen) return;
    message.seq = screen.seq;
    message.epoch = screen.epoch;
    clickedAt = performance.now();
    for (const b of document.querySelectorAll("button")) b.disabled = true;
    ws.send(JSON.stringify(message));
  }

  // --- the floor plan: the viewer's house data, the agent's own beliefs -----------------
  function drawPlan(plan, world) {
    const svg = sv("svg", { class: "plan", id: "plan", role: "img" });
    const rooms = plan.rooms;
    if (!rooms.length) return svg;
    svg.setAttribute("viewBox", cpartnrPlan.viewBox(rooms));
    cpartnrPlan.roomRects(rooms).forEach((rect, i) => {
      if (rooms[i][0] === screen.room) rect.setAttribute("class", "room here");
      svg.appendChild(rect);
    });
    for (const d of plan.doors) svg.appendChild(cpartnrPlan.doorLine(d, rooms));
    for (const r of rooms) svg.appendChild(cpartnrPlan.roomLabel(r).label);
    const at = {};
    for (const f of plan.furniture) {
      at[f[0]] = f;
      if (f[4]) continue;
      const s = 0.34;
      const box = sv("rect", { x: f[2] - s / 2, y: f[3] - s / 2, width: s, height: s, rx: 0.05, class: "furn" });
      box.appendChild(sv("title", {}, f[0] + " (" + f[1] + ")"));
      svg.appendChild(box);
      svg.appendChild(sv("text", { x: f[2] + s / 2 + 0.05, y: f[3] + 0.09, class: "furnlabel" }, f[0]));
    }
    const stacks = {};
    for (const o of world.objects) {
      const f = o.furniture ? at[o.furniture] : null;
      if (!f) continue;
      const k = stacks[f[0]] = (stacks[f[0]] || 0) + 1;
      const g = sv("g", { class: "obj", transform: "translate(" + (f[2] + 0.22) + "," + (f[3] + 0.2 + 0.28 * (k - 1)) + ")" });
      g.appendChild(sv("circle", { r: 0.09 }));
      g.appendChild(sv("text", { x: 0.14, y: 0.08, class: "objlabel" }, o.name));
      g.appendChild(sv("title", {}, o.name + ": " + o.where));
      svg.appendChild(g);
    }
    return svg;
  }

  // --- screens -------------------------------------------------------------------------
  function header(s) {
    const h = el("header");
    h.appendChild(el("span", { class: "label" }, s.label || ""));
    if (s.screen === "decision") {
      h.appendChild(el("span", { id: "step" }, "sim step " + s.step));
      h.appendChild(el("span", {}, "you are the " + s.role + (s.room ? ", in " + s.room : "")));
    }
    return h;
  }

  function decision(s) {
    const main = el("div", { class: "decision" });
    const left = el("div", { class: "col" });
    const task = section("Your task");
    task.appendChild(el("p", { id: "instruction" }, s.instruction));
    left.appendChild(task);
    const last = section("Last result");
    if (s.last_action) last.appendChild(el("p", { class: "action" }, s.last_action));
    last.appendChild(el("p", { id: "result", class: s.last_success === false ? "fail" : "" },
      s.result || (s.woken ? "" : "(the episode starts)")));
    left.appendChild(last);
    const msgs = section("Messages received");
    msgs.setAttribute("id", "messages");
    if (!s.messages.length) msgs.appendChild(el("p", { class: "none" }, "none since your last action"));
    for (const m of s.messages) msgs.appendChild(el("p", { class: "msg" }, m));
    left.appendChild(msgs);
    if (s.sent.length) {
      const sent = section("Your messages");
      for (const m of s.sent) sent.appendChild(el("p", { class: "sent" }, m));
      left.appendChild(sent);
    }
    const plan = section("Floor plan (as you know it)");
    plan.appendChild(drawPlan(s.plan, s.world));
    left.appendChild(plan);
    main.appendChild(left);

    const right = el("div", { class: "col" });
    right.appendChild(tools(s));
    const known = section("What you know");
    known.setAttribute("id", "known");
    const objs = el("ul", { id: "objects" });
    if (!s.world.objects.length) objs.appendChild(el("li", { class: "none" }, "No objects found yet"));
    for (const o of s.world.objects) {
      const states = Object.keys(o.states).map(k => k + ": " + o.states[k]).join(", ");
      objs.appendChild(el("li", {}, o.name + " — " + o.where + (states ? " (" + states + ")" : "")));
    }
    known.appendChild(el("h3", {}, "Objects"));
    known.appendChild(objs);
    known.appendChild(el("h3", {}, "Rooms and furniture"));
    const rooms = el("ul", { id: "rooms" });
    for (const r of s.world.rooms) rooms.appendChild(el("li", {}, r[0] + ": " + r[1].join(", ")));
    known.appendChild(rooms);
    right.appendChild(known);
    const llm = section("What an LLM agent would read");
    const toggle = el("button", { id: "toggle-llm", type: "button", title: "shortcut: t" },
      showLLM ? "hide" : "show");
    const pre = el("pre", { id: "llm-text" }, s.llm_text);
    pre.hidden = !showLLM;
    toggle.addEventListener("click", () => { showLLM = !showLLM; pre.hidden = !showLLM; toggle.textContent = showLLM ? "hide" : "show"; });
    llm.appendChild(toggle);
    llm.appendChild(pre);
    right.appendChild(llm);
    main.appendChild(right);
    return main;
  }

  const KEYS = { Navigate: "n", Explore: "e", Pick: "p", Place: "l", Open: "o", Close: "c", Wait: "w", Done: "d", Rearrange: "r" };
  function tools(s) {
    const box = section("Your action", "tools");
    box.setAttribute("id", "tools");
    const row = el("div", { class: "toolrow" });
    const picker = el("div", { id: "picker" });
    for (const t of s.tools) {
      if (t.name === "SendMessageTool") continue;
      const key = KEYS[t.name];
      const b = el("button", { type: "button", "data-tool": t.name, title: t.usage + (key ? " (shortcut: " + key + ")" : "") }, t.name);
      if (key) b.dataset.key = key;
      b.disabled = t.calls.length === 0;
      b.addEventListener("click", () => {
        if (t.calls.length === 1 && t.calls[0] === t.name + "[]") { send({ type: "action", action: t.calls[0] }); return; }
        openPicker(picker, t);
      });
      row.appendChild(b);
    }
    box.appendChild(row);
    box.appendChild(picker);
    const msgTool = s.tools.find(t => t.name === "SendMessageTool");
    if (msgTool) {
      const form = el("form", { id: "message-form" });
      const area = el("textarea", { id: "message", rows: 2, maxlength: 2000, placeholder: "a message to your partner (shortcut: m; Enter sends)" });
      const b = el("button", { type: "submit", id: "send" }, "Send message");
      form.appendChild(area); form.appendChild(b);
      form.addEventListener("submit", ev => {
        ev.preventDefault();
        const text = area.value.replace(/[\r\n]+/g, " ").trim();
        if (text) send({ type: "action", action: "SendMessageTool[" + text + "]" });
      });
      area.addEventListener("keydown", ev => { if (ev.key === "Enter" && !ev.shiftKey) { ev.preventDefault(); form.requestSubmit(); } });
      box.appendChild(form);
    }
    return box;
  }
  function openPicker(picker, t) {
    picker.replaceChildren();
    picker.appendChild(el("p", { class: "desc" }, t.usage + ": " + t.description));
    const select = el("select", { id: "call", size: Math.min(10, Math.max(2, t.calls.length)) });
    const fill = words => {
      select.replaceChildren();
      for (const c of t.calls) {
        const low = c.toLowerCase();
        if (words.every(w => low.includes(w))) select.appendChild(el("option", { value: c }, c));
      }
      select.selectedIndex = 0;
    };
    fill([]);
    if (t.calls.length > 10) {
      const filter = el("input", { id: "filter", type: "search", placeholder: "filter: type words (cup table)" });
      filter.addEventListener("input", () => fill(filter.value.toLowerCase().split(/\s+/).filter(Boolean)));
      filter.addEventListener("keydown", ev => {
        if (ev.key === "Enter") { ev.preventDefault(); act(); }
        if (ev.key === "ArrowDown") { ev.preventDefault(); select.focus(); }
      });
      picker.appendChild(filter);
    }
    const go = el("button", { type: "button", id: "go" }, "Do it");
    const act = () => { if (select.value) send({ type: "action", action: select.value }); };
    go.addEventListener("click", act);
    select.addEventListener("dblclick", act);
    select.addEventListener("keydown", ev => { if (ev.key === "Enter") { ev.preventDefault(); act(); } });
    picker.appendChild(select);
    picker.appendChild(go);
    (document.getElementById("filter") || select).focus();
  }

  function instructions(s) {
    const box = section(s.title || "Instructions");
    for (const p of (s.text || "").split(/\n\s*\n/)) box.appendChild(el("p", {}, p.trim()));
    const b = el("button", { type: "button", id: "continue" }, s.button || "Continue");
    b.addEventListener("click", () => send({ type: "continue" }));
    box.appendChild(b);
    return box;
  }

  function questionnaire(s) {
    const form = el("form", { id: "questionnaire" });
    form.appendChild(el("h2", {}, s.title || "A few questions"));
    if (s.intro) form.appendChild(el("p", {}, s.intro));
    if (s.notice) form.appendChild(el("p", { class: "fail", id: "notice" }, s.notice));
    for (const item of s.items) {
      const fs = el("fieldset", { "data-item": item.id });
      fs.appendChild(el("legend", {}, item.text));
      if (item.kind === "likert") {
        const scale = el("div", { class: "scale" });
        scale.appendChild(el("span", { class: "end" }, item.low || ""));
        for (let v = 1; v <= item.points; v++) {
          const id = item.id + "-" + v;
          const lab = el("label", { for: id });
          const r = el("input", { type: "radio", name: item.id, value: String(v), id: id });
          if (item.required) r.required = true;
          lab.appendChild(r);
          lab.appendChild(document.createTextNode(String(v)));
          scale.appendChild(lab);
        }
        scale.appendChild(el("span", { class: "end" }, item.high || ""));
        fs.appendChild(scale);
      } else {
        fs.appendChild(el("textarea", { name: item.id, rows: 3, maxlength: 4000 }));
      }
      form.appendChild(fs);
    }
    const b = el("button", { type: "submit", id: "submit" }, "Submit");
    form.appendChild(b);
    form.addEventListener("submit", ev => {
      ev.preventDefault();
      const answers = {};
      for (const item of s.items) {
        if (item.kind === "likert") {
          const c = form.querySelector("input[name='" + item.id + "']:checked");
          answers[item.id] = c ? Number(c.value) : null;
        } else {
          answers[item.id] = form.querySelector("textarea[name='" + item.id + "']").value;
        }
      }
      send({ type: "questionnaire", answers: answers });
    });
    return form;
  }

  function message(s) {
    const box = section(s.title || "");
    box.appendChild(el("p", { id: "notice" }, s.text || "Please wait…"));
    return box;
  }

  function render(s) {
    screen = s;
    const parts = [header(s)];
    if (s.screen === "decision") parts.push(decision(s));
    else if (s.screen === "instructions") parts.push(instructions(s));
    else if (s.screen === "questionnaire") parts.push(questionnaire(s));
    else parts.push(message(s));
    app.replaceChildren(...parts);
    app.dataset.screen = s.screen;
    app.dataset.seq = String(s.seq);
    if (clickedAt !== null) {
      window.cpartnrRoundTrips.push(performance.now() - clickedAt);
      clickedAt = null;
    }
  }

  document.addEventListener("keydown", ev => {
    if (!screen || screen.screen !== "decision" || ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const tag = (ev.target && ev.target.tagName) || "";
    if (tag === "TEXTAREA" || tag === "INPUT" || tag === "SELECT") {
      if (ev.key === "Escape") ev.target.blur();
      return;
    }
    if (ev.key === "m") { const a = document.getElementById("message"); if (a) { ev.preventDefault(); a.focus(); } return; }
    if (ev.key === "t") { document.getElementById("toggle-llm").click(); return; }
    const b = document.querySelector("button[data-key='" + ev.key + "']");
    if (b && !b.disabled) { ev.preventDefault(); b.click(); }
  });

  function connect() {
    const scheme = location.protocol === "https:" ? "wss://" : "ws://";
    ws = new WebSocket(scheme + location.host + BOOT.ws);
    ws.onopen = () => { retry = 250; status.textContent = "connected"; status.className = "ok"; };
    ws.onmessage = ev => render(JSON.parse(ev.data));
    ws.onclose = () => {
      status.textContent = "connection lost; reconnecting…"; status.className = "lost";
      setTimeout(connect, retry);
      retry = Math.min(4000, retry * 2);
    };
  }
  connect();
})();
