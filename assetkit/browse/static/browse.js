// Filters of the catalog browser: each <select data-facet data-grid> hides the cards of its grid
// whose data-<facet> differs from the chosen value; group headings with no card left are hidden.
(function () {
  "use strict";
  function apply(gridId) {
    var grid = document.getElementById(gridId);
    if (!grid) { return; }
    var selects = document.querySelectorAll("select[data-grid='" + gridId + "']");
    var wanted = [];
    selects.forEach(function (s) { if (s.value) { wanted.push([s.getAttribute("data-facet"), s.value]); } });
    var shown = 0;
    var cards = grid.querySelectorAll(".card");
    cards.forEach(function (card) {
      var ok = wanted.every(function (w) { return card.getAttribute("data-" + w[0]) === w[1]; });
      card.classList.toggle("hidden", !ok);
      if (ok) { shown += 1; }
    });
    grid.querySelectorAll("h3.group").forEach(function (h) {
      var any = false;
      for (var el = h.nextElementSibling; el && !el.matches("h3.group"); el = el.nextElementSibling) {
        if (el.matches(".card") && !el.classList.contains("hidden")) { any = true; break; }
      }
      h.classList.toggle("hidden", !any);
    });
    var counter = document.getElementById(gridId.replace(/^grid-/, "shown-"));
    if (counter) { counter.textContent = shown + " of " + cards.length + " shown"; }
  }
  document.querySelectorAll("select[data-grid]").forEach(function (s) {
    s.addEventListener("change", function () { apply(s.getAttribute("data-grid")); });
  });
})();
