/* rtbench report — vanilla JS, no dependencies, works from file://.
   1. filters: all / failures / deviations + scene-name text filter, applied to every [data-filter-row]
   2. swap: click an engine's image to show the reference's in its place (and back)
   3. wipe: a slider that reveals image B over image A */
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

  function init() { initFilters(); initSwap(); initWipe(); }
  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", init); } else { init(); }
})();
