"use strict";
// Shared by the viewer's episode page and the web agent's page, put in front of each
// page's own script (one script, one hash): elements whose texts go in as textContent,
// never as markup, and the house's rooms, doors and room names on an SVG floor plan.
const cpartnrPlan = (function () {
  const SVGNS = "http://www.w3.org/2000/svg";
  const PALETTE = ["#eef4ff", "#fff4e8", "#eefaf1", "#fbeefb", "#f3f0ff", "#ecfeff", "#fefce8"];
  const MARGIN = 0.6; // metres of floor plan around the rooms

  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  function sv(tag, attrs, text) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  // The viewBox of rooms [id, type, x, y, w, d], with a margin.
  function viewBox(rooms) {
    let minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
    for (const r of rooms) {
      minX = Math.min(minX, r[2]); minY = Math.min(minY, r[3]);
      maxX = Math.max(maxX, r[2] + r[4]); maxY = Math.max(maxY, r[3] + r[5]);
    }
    const M = MARGIN;
    return [minX - M, minY - M, maxX - minX + 2 * M, maxY - minY + 2 * M].join(" ");
  }
  // One rect per room, rooms of one type in one colour.
  function roomRects(rooms) {
    const types = [];
    for (const r of rooms) if (!types.includes(r[1])) types.push(r[1]);
    return rooms.map(r => sv("rect", { x: r[2], y: r[3], width: r[4], height: r[5], class: "room",
      fill: PALETTE[types.indexOf(r[1]) % PALETTE.length] }));
  }
  // A door [x, y] as a short line along the wall it lies in.
  function doorLine(d, rooms) {
    const horizontal = rooms.some(r => Math.abs(r[3] - d[1]) < 1e-6 || Math.abs(r[3] + r[5] - d[1]) < 1e-6);
    const h = 0.45;
    return sv("line", horizontal
      ? { x1: d[0] - h, y1: d[1], x2: d[0] + h, y2: d[1], class: "door" }
      : { x1: d[0], y1: d[1] - h, x2: d[0], y2: d[1] + h, class: "door" });
  }
  // A room's name at its top left; small rooms get a smaller one, to stay inside their walls.
  function roomLabel(r) {
    const size = Math.min(0.42, 1.5 * (r[4] - 0.3) / Math.max(1, r[0].length));
    const label = sv("text", { x: r[2] + 0.15, y: r[3] + 0.15 + size, class: "roomname" }, r[0]);
    label.style.fontSize = size.toFixed(3) + "px";
    return { label: label, size: size };
  }
  return { SVGNS, el, sv, viewBox, roomRects, doorLine, roomLabel };
})();
