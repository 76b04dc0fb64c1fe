/* uavhitch plan viewer: plain canvas, no libraries, works offline (MIT, uavhitch).
 *
 * The page carries its data as JSON in <script type="application/json"
 * id="uavhitch-data"> (written by uavhitch.viewer; "<", ">" and "&" escaped), parsed
 * with JSON.parse. Every name from the data is shown with textContent, never as markup.
 * Coordinates are projected metres relative to DATA.origin; times are plan seconds.
 */
(function () {
  "use strict";

  var DATA = JSON.parse(document.getElementById("uavhitch-data").textContent);
  var STATE_NAMES = ["idle", "flying", "waiting", "riding", "holding"];
  var STATE_COLORS = ["#8d8d8d", "#1565c0", "#ef6c00", "#2e7d32", "#c62828"];
  var KIND_NAMES = ["fly", "hold", "ride"];
  var NODE_DEPOT = 0, NODE_PACKAGE = 1, NODE_INTERCHANGE = 2;

  var nodes = DATA.nodes;
  var nNodes = nodes.id.length;
  var panels = DATA.panels;
  var tEnd = Math.max(DATA.t_end, 1);

  // ------------------------------------------------------------------ DOM helpers
  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    if (attrs) {
      for (var k in attrs) {
        if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, attrs[k]);
      }
    }
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  function clear(e) { while (e.firstChild) e.removeChild(e.firstChild); }
  function fmtT(t) {
    if (t === null || t === undefined || !isFinite(t)) return "–";
    var s = Math.max(0, t), h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60);
    var sec = s % 60;
    return s.toFixed(1) + " s (" + String(h).padStart(2, "0") + ":" +
      String(m).padStart(2, "0") + ":" + sec.toFixed(0).padStart(2, "0") + ")";
  }
  function num(t) { return (t === null || t === undefined) ? "–" : Number(t).toFixed(1); }

  document.title = DATA.title;
  document.getElementById("title").textContent = DATA.title;
  var subtitle = document.getElementById("subtitle");
  subtitle.textContent = DATA.subtitle;

  // ------------------------------------------------------------------ geometry
  var minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
  function grow(x, y) {
    if (x < minX) minX = x; if (x > maxX) maxX = x;
    if (y < minY) minY = y; if (y > maxY) maxY = y;
  }
  for (var i = 0; i < nNodes; i++) grow(nodes.x[i], nodes.y[i]);
  if (DATA.road) for (var r = 0; r < DATA.road.x.length; r++) grow(DATA.road.x[r], DATA.road.y[r]);
  if (!isFinite(minX)) { minX = minY = 0; maxX = maxY = 1; }
  var spanX = Math.max(maxX - minX, 1), spanY = Math.max(maxY - minY, 1);

  // view transform shared by all panels: screen = (x - cx) * scale + w/2
  var view = { cx: (minX + maxX) / 2, cy: (minY + maxY) / 2, scale: 1 };

  // ------------------------------------------------------------------ panels
  var area = document.getElementById("panels");
  var P = panels.map(function (panel, k) {
    var box = el("div", { "class": "panel" });
    var head = el("div", { "class": "panel-head" });
    head.appendChild(el("span", { "class": "panel-label" }, panel.label));
    head.appendChild(el("span", { "class": "panel-stats" },
      "makespan " + num(panel.makespan) + " s · " + panel.uavs.length + " UAVs · " +
      panel.n_legs + " legs · " + panel.n_failed + " failed"));
    var counts = el("span", { "class": "panel-counts" });
    head.appendChild(counts);
    box.appendChild(head);
    var canvas = el("canvas", { "class": "map", "data-panel": String(k) });
    box.appendChild(canvas);
    area.appendChild(box);
    return {
      data: panel, box: box, canvas: canvas, counts: counts,
      ctx: canvas.getContext("2d"), staticCanvas: document.createElement("canvas"),
      pkgCanvas: document.createElement("canvas"), pkgT: null, pkgK: 0,
      deliveries: deliveryOrder(panel),
      positions: new Float64Array(panel.uavs.length * 2), states: new Int8Array(panel.uavs.length),
      cursor: new Int32Array(panel.uavs.length)
    };
  });

  function deliveryOrder(panel) {
    var out = [];
    for (var i = 0; i < nNodes; i++) if (panel.pkg_status[i] === 0) out.push(i);
    out.sort(function (a, b) { return panel.pkg_time[a] - panel.pkg_time[b]; });
    return out;
  }
  var dpr = window.devicePixelRatio || 1;
  var SPRITE_R = 5.5;
  var SPRITES = STATE_COLORS.map(function (colour) {
    var cv = document.createElement("canvas"), size = Math.ceil(2 * SPRITE_R * dpr);
    cv.width = size; cv.height = size;
    var g = cv.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = colour; g.strokeStyle = "#ffffff"; g.lineWidth = 1;
    g.beginPath(); g.arc(SPRITE_R, SPRITE_R, 4.5, 0, 2 * Math.PI); g.fill(); g.stroke();
    return cv;
  });
  var cssW = 100, cssH = 100;
  var hook = {
    ready: false, roadSegmentsDrawn: 0, routesDrawn: 0, frames: 0, panels: P.length,
    errors: []
  };
  window.uavhitchView = hook;

  function fit() {
    var w = P[0].canvas.clientWidth || 600, h = P[0].canvas.clientHeight || 400;
    view.scale = 0.92 * Math.min(w / spanX, h / spanY);
    view.cx = (minX + maxX) / 2; view.cy = (minY + maxY) / 2;
  }
  function sx(x) { return (x - view.cx) * view.scale + cssW / 2; }
  function sy(y) { return cssH / 2 - (y - view.cy) * view.scale; }

  function resize() {
    cssW = P[0].canvas.clientWidth || 600; cssH = P[0].canvas.clientHeight || 400;
    P.forEach(function (p) {
      p.canvas.width = Math.round(cssW * dpr); p.canvas.height = Math.round(cssH * dpr);
      p.staticCanvas.width = p.canvas.width; p.staticCanvas.height = p.canvas.height;
      p.pkgCanvas.width = p.canvas.width; p.pkgCanvas.height = p.canvas.height;
    });
    drawStatic();
  }

  // ------------------------------------------------------------------ static layer
  function drawStatic() {
    var segments = 0, routes = 0;
    P.forEach(function (p) {
      var c = p.staticCanvas.getContext("2d");
      c.setTransform(dpr, 0, 0, dpr, 0, 0);
      c.fillStyle = "#fbfbf8"; c.fillRect(0, 0, cssW, cssH);
      if (DATA.road) {
        var rx = DATA.road.x, ry = DATA.road.y, e = DATA.road.e;
        c.strokeStyle = "#c9c9c2"; c.lineWidth = 1; c.beginPath();
        for (var j = 0; j < e.length; j += 2) {
          c.moveTo(sx(rx[e[j]]), sy(ry[e[j]])); c.lineTo(sx(rx[e[j + 1]]), sy(ry[e[j + 1]]));
        }
        c.stroke();
        segments = e.length / 2;
      }
      c.strokeStyle = "rgba(141, 110, 99, 0.45)"; c.lineWidth = 2.2;
      DATA.routes.forEach(function (route) {
        var xy = route.xy;
        if (xy.length < 4) return;
        c.beginPath(); c.moveTo(sx(xy[0]), sy(xy[1]));
        for (var j = 2; j < xy.length; j += 2) c.lineTo(sx(xy[j]), sy(xy[j + 1]));
        c.stroke(); routes++;
      });
      for (var i = 0; i < nNodes; i++) {
        var x = sx(nodes.x[i]), y = sy(nodes.y[i]), kind = nodes.k[i];
        if (kind === NODE_INTERCHANGE) {
          c.fillStyle = "#ffffff"; c.strokeStyle = "#5d4037"; c.lineWidth = 1.3;
          c.beginPath(); c.arc(x, y, 3.2, 0, 2 * Math.PI); c.fill(); c.stroke();
        } else if (kind === NODE_DEPOT) {
          c.fillStyle = "#212121"; c.fillRect(x - 5, y - 5, 10, 10);
        }
      }
    });
    P.forEach(function (p) { p.pkgT = null; });
    hook.roadSegmentsDrawn = segments; hook.routesDrawn = routes;
  }

  // ------------------------------------------------------------------ package layer
  // Every package is a small square: hollow until delivered, then filled; failed ones a
  // red cross. The layer is redrawn whole only when time goes back or the view changes;
  // while time runs forward only the newly delivered squares are painted over, so a
  // frame costs the same with 10,000 packages as with 10.
  function packageRect(g, i, filled) {
    var x = sx(nodes.x[i]), y = sy(nodes.y[i]);
    if (filled) { g.fillStyle = "#9575cd"; g.fillRect(x - 2.5, y - 2.5, 5, 5); }
    else { g.strokeStyle = "#7e57c2"; g.lineWidth = 1.2; g.strokeRect(x - 2.5, y - 2.5, 5, 5); }
  }
  function packageLayer(p) {
    var d = p.data, g = p.pkgCanvas.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (p.pkgT === null || t < p.pkgT) {
      g.clearRect(0, 0, cssW, cssH);
      var crosses = new Path2D(), pending = new Path2D();
      for (var i = 0; i < nNodes; i++) {
        if (nodes.k[i] !== NODE_PACKAGE) continue;
        var x = sx(nodes.x[i]), y = sy(nodes.y[i]);
        if (d.pkg_status[i] === 1) {
          crosses.moveTo(x - 4, y - 4); crosses.lineTo(x + 4, y + 4);
          crosses.moveTo(x + 4, y - 4); crosses.lineTo(x - 4, y + 4);
        } else {
          pending.rect(x - 2.5, y - 2.5, 5, 5);
        }
      }
      g.strokeStyle = "#7e57c2"; g.lineWidth = 1.2; g.stroke(pending);
      g.strokeStyle = "#c62828"; g.lineWidth = 2; g.stroke(crosses);
      p.pkgK = 0;
    }
    var order = p.deliveries;
    while (p.pkgK < order.length && d.pkg_time[order[p.pkgK]] <= t) {
      packageRect(g, order[p.pkgK], true); p.pkgK++;
    }
    p.pkgT = t;
  }

  // ------------------------------------------------------------------ animation
  var t = 0;
  function position(p, u, time) {
    var tr = p.data.uavs[u], T = tr.t, n = T.length;
    if (n === 0) return -1;
    var k;
    if (time <= T[0]) { k = 0; }
    else if (time >= T[n - 1]) { k = n - 1; }
    else {
      // cursor: start from the last segment (play moves forward), else bisect
      k = p.cursor[u];
      if (!(k < n - 1 && T[k] <= time && time < T[k + 1])) {
        var lo = 0, hi = n - 1;
        while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (T[mid] <= time) lo = mid; else hi = mid; }
        k = lo;
      }
    }
    p.cursor[u] = k;
    var x = tr.x[k], y = tr.y[k], s = 0;
    if (k < n - 1 && time > T[k]) {
      var f = (time - T[k]) / (T[k + 1] - T[k] || 1);
      x += (tr.x[k + 1] - x) * f; y += (tr.y[k + 1] - y) * f; s = tr.s[k];
    } else if (k < n - 1 && time === T[k]) {
      s = tr.s[k];
    }
    p.positions[2 * u] = x; p.positions[2 * u + 1] = y; p.states[u] = s;
    return s;
  }

  var selected = null;  // {type: "uav"|"node", panel, index}

  function drawPanel(p) {
    var c = p.ctx;
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(p.staticCanvas, 0, 0);
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    var d = p.data;
    // interchange occupancy now: a ring sized by the count
    for (var q = 0; q < d.occ_nodes.length; q++) {
      var iv = d.occ[q], count = 0;
      for (var j = 0; j < iv.length; j += 3) if (iv[j] <= t && t < iv[j + 1]) count++;
      if (count > 0) {
        var ni = d.occ_nodes[q];
        c.strokeStyle = count > DATA.capacity ? "#c62828" : "#ef6c00"; c.lineWidth = 2;
        c.beginPath(); c.arc(sx(nodes.x[ni]), sy(nodes.y[ni]), 5 + 2 * count, 0, 2 * Math.PI); c.stroke();
      }
    }
    // packages: a layer of their own, updated as deliveries happen (see packageLayer)
    packageLayer(p);
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(p.pkgCanvas, 0, 0);
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    // the selected UAV's whole track
    if (selected && selected.type === "uav" && selected.panel === P.indexOf(p)) {
      var tr = d.uavs[selected.index];
      c.strokeStyle = "rgba(21, 101, 192, 0.75)"; c.lineWidth = 2; c.beginPath();
      for (var k = 0; k < tr.x.length; k++) {
        if (k === 0) c.moveTo(sx(tr.x[k]), sy(tr.y[k])); else c.lineTo(sx(tr.x[k]), sy(tr.y[k]));
      }
      c.stroke();
    }
    // UAVs: one pre-drawn marker per state, copied (cheap even in software rendering)
    var counts = [0, 0, 0, 0, 0];
    c.setTransform(1, 0, 0, 1, 0, 0);
    var half = SPRITE_R * dpr;
    for (var u = 0; u < d.uavs.length; u++) {
      var s = position(p, u, t);
      if (s < 0) continue;
      counts[s]++;
      var px = Math.round(sx(p.positions[2 * u]) * dpr - half);
      var py = Math.round(sy(p.positions[2 * u + 1]) * dpr - half);
      c.drawImage(SPRITES[s], px, py);
    }
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (selected && selected.type === "uav" && selected.panel === P.indexOf(p)) {
      var su = selected.index;
      c.strokeStyle = "#000"; c.lineWidth = 2; c.beginPath();
      c.arc(sx(p.positions[2 * su]), sy(p.positions[2 * su + 1]), 7.5, 0, 2 * Math.PI); c.stroke();
    }
    p.counts.textContent = STATE_NAMES.map(function (n, k2) { return n + " " + counts[k2]; }).join(" · ");
  }

  function draw() {
    P.forEach(drawPanel);
    hook.frames++;
  }

  // ------------------------------------------------------------------ time controls
  var slider = document.getElementById("time");
  var clock = document.getElementById("clock");
  var playBtn = document.getElementById("play");
  var speedSel = document.getElementById("speed");
  slider.max = String(tEnd); slider.step = "any";
  var playing = false, lastFrame = null, hashTimer = null;

  function setTime(value, fromHash) {
    t = Math.min(Math.max(Number(value) || 0, 0), tEnd);
    slider.value = String(t);
    clock.textContent = "t = " + fmtT(t);
    if (!fromHash) {
      if (hashTimer) clearTimeout(hashTimer);
      hashTimer = setTimeout(function () {
        try { history.replaceState(null, "", "#t=" + t.toFixed(1)); } catch (e) { /* file: URLs */ }
      }, playing ? 500 : 0);
    }
    draw();
    if (selected && selected.type === "node") showNode(selected.index);
  }
  slider.addEventListener("input", function () { setTime(slider.value); });
  function tick(now) {
    if (!playing) return;
    if (lastFrame !== null) {
      var next = t + (now - lastFrame) / 1000 * Number(speedSel.value);
      if (next >= tEnd) { next = tEnd; playing = false; playBtn.textContent = "▶ play"; }
      setTime(next);
    }
    lastFrame = now;
    if (playing) requestAnimationFrame(tick);
  }
  playBtn.addEventListener("click", function () {
    playing = !playing;
    playBtn.textContent = playing ? "❚❚ pause" : "▶ play";
    if (playing) { if (t >= tEnd) t = 0; lastFrame = null; requestAnimationFrame(tick); }
  });
  function timeFromHash() {
    var m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(location.hash);
    return m ? Number(m[1]) : null;
  }
  window.addEventListener("hashchange", function () {
    var h = timeFromHash(); if (h !== null && isFinite(h)) setTime(h, true);
  });

  // ------------------------------------------------------------------ pan and zoom
  var drag = null;
  P.forEach(function (p) {
    p.canvas.addEventListener("wheel", function (ev) {
      ev.preventDefault();
      var rect = p.canvas.getBoundingClientRect();
      var mx = ev.clientX - rect.left, my = ev.clientY - rect.top;
      var wx = (mx - cssW / 2) / view.scale + view.cx, wy = (cssH / 2 - my) / view.scale + view.cy;
      var f = Math.exp(-ev.deltaY * 0.0015);
      view.scale *= f;
      view.cx = wx - (mx - cssW / 2) / view.scale; view.cy = wy - (cssH / 2 - my) / view.scale;
      drawStatic(); draw();
    }, { passive: false });
    p.canvas.addEventListener("mousedown", function (ev) {
      drag = { x: ev.clientX, y: ev.clientY, cx: view.cx, cy: view.cy, moved: false };
    });
    p.canvas.addEventListener("click", function (ev) {
      if (drag && drag.moved) return;
      var rect = p.canvas.getBoundingClientRect();
      pick(P.indexOf(p), ev.clientX - rect.left, ev.clientY - rect.top);
    });
  });
  window.addEventListener("mousemove", function (ev) {
    if (!drag) return;
    var dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
    if (drag.moved) {
      view.cx = drag.cx - dx / view.scale; view.cy = drag.cy + dy / view.scale;
      drawStatic(); draw();
    }
  });
  window.addEventListener("mouseup", function () { setTimeout(function () { drag = null; }, 0); });
  document.getElementById("fit").addEventListener("click", function () { fit(); drawStatic(); draw(); });

  // ------------------------------------------------------------------ picking and info
  var info = document.getElementById("info");
  function pick(k, mx, my) {
    var p = P[k], best = -1, bestD = 81;
    for (var u = 0; u < p.data.uavs.length; u++) {
      if (p.data.uavs[u].t.length === 0) continue;
      var dx = sx(p.positions[2 * u]) - mx, dy = sy(p.positions[2 * u + 1]) - my, d2 = dx * dx + dy * dy;
      if (d2 < bestD) { bestD = d2; best = u; }
    }
    if (best >= 0) { selectUav(k, best); return; }
    var bestN = -1; bestD = 81;
    for (var i = 0; i < nNodes; i++) {
      var ex = sx(nodes.x[i]) - mx, ey = sy(nodes.y[i]) - my, e2 = ex * ex + ey * ey;
      if (e2 < bestD) { bestD = e2; bestN = i; }
    }
    if (bestN >= 0) { selected = { type: "node", panel: k, index: bestN }; showNode(bestN); draw(); }
  }

  function legTable(p, u) {
    var d = p.data, table = el("table", { "class": "legs" });
    var head = el("tr");
    ["#", "kind", "from", "to", "route", "board", "depart", "arrive", "package"].forEach(function (h) {
      head.appendChild(el("th", null, h));
    });
    table.appendChild(head);
    var a = d.leg_start[u], b = d.leg_start[u + 1];
    for (var j = a; j < b; j++) {
      var L = d.legs[j], row = el("tr", { "class": "leg-" + KIND_NAMES[L[0]] });
      var cells = [j - a, KIND_NAMES[L[0]], nodes.id[L[1]], nodes.id[L[2]],
        L[3] >= 0 ? DATA.route_ids[L[3]] : "", num(L[4]), num(L[5]), num(L[6]),
        L[8] >= 0 ? nodes.id[L[8]] : "–"];
      cells.forEach(function (v) { row.appendChild(el("td", null, v)); });
      if (L[5] <= t && t < L[6]) row.className += " now";
      table.appendChild(row);
    }
    return table;
  }

  function selectUav(k, u) {
    selected = { type: "uav", panel: k, index: u };
    clear(info);
    var id = P[k].data.uavs[u].id;
    info.appendChild(el("h2", null, "UAV " + id));
    P.forEach(function (p, kk) {
      var idx = p.data.uav_index[id];
      if (idx === undefined) return;
      var tr = p.data.uavs[idx], s = position(p, idx, t);
      info.appendChild(el("h3", null, p.data.label + ": " + (s >= 0 ? STATE_NAMES[s] : "no legs") +
        " at t = " + num(t) + " s, done at " + num(tr.t[tr.t.length - 1]) + " s"));
      info.appendChild(legTable(p, idx));
      if (kk !== k) { /* compare mode: both runs listed */ }
    });
    draw();
  }

  function occupancyAt(p, q, time) {
    var iv = p.data.occ[q], n = 0;
    for (var j = 0; j < iv.length; j += 3) if (iv[j] <= time && time < iv[j + 1]) n++;
    return n;
  }

  function showNode(i) {
    clear(info);
    var kindName = ["Depot", "Package", "Interchange"][nodes.k[i]];
    info.appendChild(el("h2", null, kindName + " " + nodes.id[i]));
    var facts = el("p");
    facts.textContent = (nodes.road[i] !== null ? "road node " + nodes.road[i] + " · " : "") +
      (nodes.k[i] === NODE_INTERCHANGE ? "expected wait W = " + num(nodes.w[i]) + " s" : "");
    info.appendChild(facts);
    P.forEach(function (p) {
      var d = p.data;
      if (nodes.k[i] === NODE_PACKAGE) {
        var st = d.pkg_status[i], line;
        if (st === 0) line = "delivered by " + d.uavs[d.pkg_uav[i]].id + " at t = " + num(d.pkg_time[i]) + " s";
        else if (st === 1) line = "failed: " + d.reasons[d.pkg_reason[i]];
        else line = "not in this plan";
        info.appendChild(el("p", { "class": st === 1 ? "failed" : "" }, d.label + ": " + line));
      } else if (nodes.k[i] === NODE_INTERCHANGE) {
        var q = d.occ_nodes.indexOf(i);
        info.appendChild(el("h3", null, d.label + ": " + (q < 0 ? 0 : d.occ[q].length / 3) +
          " boardings, occupied by " + (q < 0 ? 0 : occupancyAt(p, q, t)) + " now"));
        if (q < 0) return;
        info.appendChild(occupancyChart(p, q));
        var table = el("table", { "class": "legs" }), head = el("tr");
        ["UAV", "board", "depart", "waited"].forEach(function (h) { head.appendChild(el("th", null, h)); });
        table.appendChild(head);
        var iv = d.occ[q];
        for (var j = 0; j < iv.length; j += 3) {
          var row = el("tr", iv[j] <= t && t < iv[j + 1] ? { "class": "now" } : null);
          [d.uavs[iv[j + 2]].id, num(iv[j]), num(iv[j + 1]), num(iv[j + 1] - iv[j])].forEach(function (v) {
            row.appendChild(el("td", null, v));
          });
          table.appendChild(row);
        }
        info.appendChild(table);
      }
    });
  }

  function occupancyChart(p, q) {
    var w = 320, h = 70, cv = el("canvas", { "class": "occupancy", width: String(w * dpr), height: String(h * dpr) });
    cv.style.width = w + "px"; cv.style.height = h + "px";
    var c = cv.getContext("2d"); c.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.fillStyle = "#fff"; c.fillRect(0, 0, w, h);
    var iv = p.data.occ[q], ev = [];
    for (var j = 0; j < iv.length; j += 3) {
      if (iv[j + 1] > iv[j]) { ev.push([iv[j], 1]); ev.push([iv[j + 1], -1]); }  // [board, depart)
    }
    ev.sort(function (a, b) { return a[0] - b[0] || a[1] - b[1]; });
    var peak = Math.max(DATA.capacity, 1), n = 0;
    ev.forEach(function (e) { n += e[1]; peak = Math.max(peak, n); });
    function X(time) { return 4 + (w - 8) * time / tEnd; }
    function Y(count) { return h - 14 - (h - 22) * count / peak; }
    c.strokeStyle = "#c62828"; c.setLineDash([3, 3]); c.beginPath();
    c.moveTo(0, Y(DATA.capacity)); c.lineTo(w, Y(DATA.capacity)); c.stroke(); c.setLineDash([]);
    c.strokeStyle = "#ef6c00"; c.lineWidth = 1.5; c.beginPath(); c.moveTo(X(0), Y(0)); n = 0;
    ev.forEach(function (e) { c.lineTo(X(e[0]), Y(n)); n += e[1]; c.lineTo(X(e[0]), Y(n)); });
    c.lineTo(X(tEnd), Y(n)); c.stroke();
    c.strokeStyle = "#000"; c.beginPath(); c.moveTo(X(t), 0); c.lineTo(X(t), h - 10); c.stroke();
    c.fillStyle = "#555"; c.font = "10px sans-serif";
    c.fillText("occupancy over time, 0 – " + num(tEnd) + " s (capacity " + DATA.capacity + ")", 4, h - 1);
    return cv;
  }

  // ------------------------------------------------------------------ side lists
  var legend = document.getElementById("legend");
  STATE_NAMES.forEach(function (n, k) {
    var item = el("span", { "class": "key" });
    var sw = el("i"); sw.style.background = STATE_COLORS[k];
    item.appendChild(sw); item.appendChild(document.createTextNode(n));
    legend.appendChild(item);
  });
  var failedList = document.getElementById("failed");
  panels.forEach(function (d, k) {
    var ids = [];
    for (var i = 0; i < nNodes; i++) if (d.pkg_status[i] === 1) ids.push(i);
    if (!ids.length) return;
    failedList.appendChild(el("h3", null, d.label + ": " + ids.length + " failed"));
    var ul = el("ul");
    ids.slice(0, 200).forEach(function (i) {
      var li = el("li", { "class": "failed" });
      var a = el("a", { href: "#" }, nodes.id[i]);
      a.addEventListener("click", function (ev) {
        ev.preventDefault(); selected = { type: "node", panel: k, index: i }; showNode(i); draw();
      });
      li.appendChild(a);
      li.appendChild(document.createTextNode(": " + d.reasons[d.pkg_reason[i]]));
      ul.appendChild(li);
    });
    failedList.appendChild(ul);
  });

  // ------------------------------------------------------------------ test and link hooks
  hook.time = function () { return t; };
  hook.setTime = function (value) { setTime(value); return t; };
  hook.markers = function (k) {
    var p = P[k || 0], out = [];
    for (var u = 0; u < p.data.uavs.length; u++) {
      if (p.data.uavs[u].t.length === 0) continue;
      out.push({ id: p.data.uavs[u].id, x: sx(p.positions[2 * u]), y: sy(p.positions[2 * u + 1]),
        state: STATE_NAMES[p.states[u]] });
    }
    return out;
  };
  hook.world = function (k) {
    var p = P[k || 0], out = [];
    for (var u = 0; u < p.data.uavs.length; u++) {
      if (p.data.uavs[u].t.length === 0) continue;
      out.push([p.data.uavs[u].id, p.positions[2 * u], p.positions[2 * u + 1], STATE_NAMES[p.states[u]]]);
    }
    return out;
  };
  hook.screenOf = function (id) {
    var i = nodes.id.indexOf(id);
    return i < 0 ? null : [sx(nodes.x[i]), sy(nodes.y[i])];
  };
  hook.selectUav = function (k, id) { var idx = P[k].data.uav_index[id]; selectUav(k, idx); };
  hook.selectNode = function (id) { var i = nodes.id.indexOf(id); if (i >= 0) { selected = { type: "node", panel: 0, index: i }; showNode(i); } };

  window.addEventListener("resize", function () { resize(); draw(); });
  resize(); fit(); drawStatic();
  var h0 = timeFromHash();
  setTime(h0 !== null && isFinite(h0) ? h0 : 0, true);
  hook.ready = true;
})();
