/* rtbench report — vanilla JS, no dependencies, works from file://.
   1. filters: all / failures / deviations + scene-name text filter, applied to every [data-filter-row]
   2. swap: click an engine's image to show the reference's in its place (and back)
   3. wipe: a slider that reveals image B over image A
   4. pixel inspector: on opening, loads pixels/<scene id>.js (every engine's linear image as float16,
      harness/report/pixels.py); a click on its canvas shows every engine's value at that pixel and the
      difference to the reference; the canvas shows one engine's image at an exposure of ±stops; the worst
      pixel of each failed cell is a button: its values exactly and the reference's ray tree there; a click
      on an engine's FLIP or |Δ| map opens the inspector at that pixel */
(function () {
  "use strict";

  var FILTERS = {
    all: function () { return true; },
    failures: function (st) { return st.indexOf("fail") >= 0 || st.indexOf("error") >= 0; },
    deviations: function (st) { return st.indexOf("expected-deviation") >= 0; }
  };

  function applyFilters() {
    var checked = document.querySelector('input[name="rt-filter"]:checked');
    var mode = checked ? checked.value : "all";
    var box = document.getElementById("rt-scene-filter");
    var text = box ? box.value.trim().toLowerCase() : "";
    var keep = FILTERS[mode] || FILTERS.all;
    var rows = document.querySelectorAll("[data-filter-row]");
    var shown = 0, matrixRows = 0;
    rows.forEach(function (el) {
      var st = (el.getAttribute("data-statuses") || "").split(" ");
      var name = el.getAttribute("data-scene") || "";
      var ok = keep(st) && (!text || name.indexOf(text) >= 0);
      el.hidden = !ok;
      if (el.tagName === "TR") { matrixRows += 1; if (ok) { shown += 1; } }
    });
    var count = document.getElementById("rt-filter-count");
    if (count) {
      count.textContent = (mode === "all" && !text) ? "" : shown + " of " + matrixRows + " scenes shown";
    }
  }

  function initFilters() {
    document.querySelectorAll('input[name="rt-filter"]').forEach(function (r) {
      r.addEventListener("change", applyFilters);
    });
    var box = document.getElementById("rt-scene-filter");
    if (box) { box.addEventListener("input", applyFilters); }
    applyFilters();
  }

  function initSwap() {
    document.querySelectorAll("button.swap").forEach(function (btn) {
      var img = btn.querySelector("img");
      if (!img) { return; }
      btn.addEventListener("click", function () {
        var showingRef = btn.getAttribute("aria-pressed") === "true";
        img.setAttribute("src", showingRef ? btn.dataset.own : btn.dataset.ref);
        btn.setAttribute("aria-pressed", showingRef ? "false" : "true");
        btn.title = showingRef ? "click: swap with the reference image"
                               : "showing the reference; click: back to " + btn.dataset.ownLabel;
      });
    });
  }

  function initWipe() {
    document.querySelectorAll("[data-wipe]").forEach(function (w) {
      var range = w.querySelector("[data-wipe-range]");
      var selA = w.querySelector("[data-wipe-a]"), selB = w.querySelector("[data-wipe-b]");
      var imgA = w.querySelector("[data-wipe-img-a]"), imgB = w.querySelector("[data-wipe-img-b]");
      var line = w.querySelector("[data-wipe-line]");
      function update() {
        var p = Number(range.value);
        imgB.style.clipPath = "inset(0 0 0 " + p + "%)";
        line.style.left = p + "%";
      }
      range.addEventListener("input", update);
      selA.addEventListener("change", function () { imgA.setAttribute("src", selA.value); });
      selB.addEventListener("change", function () { imgB.setAttribute("src", selB.value); });
      update();
    });
  }

  function half(h) {
    var s = (h & 0x8000) ? -1 : 1, e = (h >> 10) & 0x1f, f = h & 0x3ff;
    if (e === 0) { return s * Math.pow(2, -14) * (f / 1024); }
    if (e === 31) { return f ? NaN : s * Infinity; }
    return s * Math.pow(2, e - 15) * (1 + f / 1024);
  }

  function decodeF16(b64) {
    var bin = atob(b64), n = bin.length >> 1, out = new Float32Array(n);
    for (var i = 0; i < n; i += 1) { out[i] = half(bin.charCodeAt(2 * i) | (bin.charCodeAt(2 * i + 1) << 8)); }
    return out;
  }

  function srgb8(v) {
    if (!(v > 0)) { return 0; }
    if (v >= 1) { return 255; }
    var e = v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055;
    return Math.round(255 * e);
  }

  function fmt(v) {
    if (typeof v === "string") { return v; }
    if (v === null || v === undefined) { return "—"; }
    if (!isFinite(v)) { return String(v); }
    if (v !== 0 && Math.abs(v) < 1e-3) { return v.toExponential(3); }
    return Number(v.toPrecision(4)).toString();
  }

  function cell(tr, text, tag) {
    var c = document.createElement(tag || "td");
    c.textContent = text;
    tr.appendChild(c);
    return c;
  }

  function setupInspector(box, data) {
    var canvas = box.querySelector("[data-inspect-canvas]");
    var sel = box.querySelector("[data-inspect-engine]");
    var range = box.querySelector("[data-inspect-exposure]");
    var stopsOut = box.querySelector("[data-inspect-stops]");
    var table = box.querySelector("[data-inspect-table]");
    var status = box.querySelector("[data-inspect-status]");
    var w = data.width, h = data.height, px = {}, delta = {}, ref = null;
    data.engines.forEach(function (e) { if (e.encoding !== "delta") { px[e.renderer] = decodeF16(e.f16); } });
    if (data.reference) { ref = px[data.reference]; }
    data.engines.forEach(function (e) {
      if (e.encoding !== "delta") { return; }
      var d = decodeF16(e.f16), v = new Float32Array(d.length);
      for (var i = 0; i < d.length; i += 1) { v[i] = ref[i] + d[i]; }
      delta[e.renderer] = d;
      px[e.renderer] = v;
    });
    canvas.width = w;
    canvas.height = h;
    var ctx = canvas.getContext("2d");

    function draw() {
      var stops = Number(range.value), k = Math.pow(2, stops), src = px[sel.value];
      stopsOut.textContent = (stops >= 0 ? "+" : "") + stops;
      if (!src) { return; }
      var img = ctx.createImageData(w, h), d = img.data;
      for (var i = 0, j = 0; i < w * h; i += 1, j += 3) {
        d[4 * i] = srgb8(src[j] * k);
        d[4 * i + 1] = srgb8(src[j + 1] * k);
        d[4 * i + 2] = srgb8(src[j + 2] * k);
        d[4 * i + 3] = 255;
      }
      ctx.putImageData(img, 0, 0);
      box.dataset.drawnStops = String(stops);
      box.dataset.drawnEngine = sel.value;
    }

    function show(x, y) {
      var worst = data.worst.filter(function (q) { return q.pixel[0] === x && q.pixel[1] === y; })[0];
      var o = 3 * (y * w + x);
      table.textContent = "";
      var cap = document.createElement("caption");
      cap.textContent = "pixel (" + x + ", " + y + ")" + (worst ? " — the worst pixel of " + worst.renderer
        + " (" + worst.status + "): exact float32 values" : " — float16 values");
      table.appendChild(cap);
      var head = document.createElement("tr");
      ["engine", "status", "R", "G", "B", "Δ R", "Δ G", "Δ B"].forEach(function (t) { cell(head, t, "th"); });
      table.appendChild(head);
      data.engines.forEach(function (e) {
        var tr = document.createElement("tr"), v, dv = null, c;
        tr.dataset.renderer = e.renderer;
        if (worst) {
          v = worst.values[e.renderer];
          var r = data.reference ? worst.values[data.reference] : null;
          if (v && r) {
            dv = [0, 1, 2].map(function (k) {
              return (typeof v[k] === "number" && typeof r[k] === "number") ? v[k] - r[k] : null;
            });
          }
        } else {
          v = [px[e.renderer][o], px[e.renderer][o + 1], px[e.renderer][o + 2]];
          if (delta[e.renderer]) { dv = [delta[e.renderer][o], delta[e.renderer][o + 1], delta[e.renderer][o + 2]]; }
        }
        cell(tr, e.renderer + (e.renderer === data.reference && e.renderer !== "reference" ? " (reference)" : ""));
        cell(tr, e.status || "");
        for (c = 0; c < 3; c += 1) { cell(tr, fmt(v ? v[c] : null)).dataset.value = String(v ? v[c] : ""); }
        for (c = 0; c < 3; c += 1) {
          var dc = cell(tr, e.renderer === data.reference ? "" : fmt(dv ? dv[c] : null));
          dc.dataset.value = String(dv && dv[c] !== null ? dv[c] : "");
        }
        table.appendChild(tr);
      });
      var pre = box.querySelector("[data-inspect-trace]");
      pre.hidden = !worst;
      pre.textContent = worst ? (worst.trace || worst.trace_note || "") : "";
      box.dataset.pixel = x + "," + y;
    }

    canvas.addEventListener("click", function (ev) {
      var rect = canvas.getBoundingClientRect();
      var x = Math.min(w - 1, Math.max(0, Math.floor((ev.clientX - rect.left) * w / rect.width)));
      var y = Math.min(h - 1, Math.max(0, Math.floor((ev.clientY - rect.top) * h / rect.height)));
      show(x, y);
    });
    box.querySelectorAll("[data-inspect-goto]").forEach(function (b) {
      b.addEventListener("click", function () {
        var xy = b.dataset.inspectGoto.split(",").map(Number);
        show(xy[0], xy[1]);
      });
    });
    range.addEventListener("input", draw);
    sel.addEventListener("change", draw);
    box.rtInspect = function (engine, x, y) {
      if (engine && px[engine]) { sel.value = engine; }
      draw();
      show(x, y);
    };
    draw();
    status.textContent = "click a pixel; " + data.engines.length + " engine images (" + w + "×" + h + ")";
    box.dataset.ready = "true";
    if (box.rtPending) { box.rtInspect.apply(null, box.rtPending); box.rtPending = null; }
  }

  function initMapClicks() {
    // a click on an engine's FLIP or |Δ| map opens the scene's inspector at that pixel, with that engine shown
    document.querySelectorAll("[data-inspect-from] img").forEach(function (img) {
      img.style.cursor = "crosshair";
      img.addEventListener("click", function (ev) {
        var scene = img.closest("article.scene"), box = scene && scene.querySelector("[data-inspector]");
        if (!box) { return; }
        var rect = img.getBoundingClientRect(), w = img.naturalWidth, h = img.naturalHeight;
        var x = Math.min(w - 1, Math.max(0, Math.floor((ev.clientX - rect.left) * w / rect.width)));
        var y = Math.min(h - 1, Math.max(0, Math.floor((ev.clientY - rect.top) * h / rect.height)));
        var engine = img.closest("[data-inspect-from]").dataset.inspectFrom;
        if (box.dataset.ready === "true") { box.rtInspect(engine, x, y); } else { box.rtPending = [engine, x, y]; }
        box.open = true;
        box.scrollIntoView({block: "nearest"});
      });
    });
  }

  function initInspectors() {
    document.querySelectorAll("[data-inspector]").forEach(function (box) {
      box.addEventListener("toggle", function () {
        if (!box.open || box.dataset.loading) { return; }
        box.dataset.loading = "true";
        var key = box.dataset.key, store = window.RTBENCH_PIXELS || {};
        if (store[key]) { setupInspector(box, store[key]); return; }
        var s = document.createElement("script");
        s.src = box.dataset.script;
        s.onload = function () { setupInspector(box, (window.RTBENCH_PIXELS || {})[key]); };
        s.onerror = function () {
          box.querySelector("[data-inspect-status]").textContent = "cannot load " + box.dataset.script;
        };
        document.head.appendChild(s);
      });
    });
  }

  function init() { initFilters(); initSwap(); initWipe(); initInspectors(); initMapClicks(); }
  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", init); } else { init(); }
})();
