/* Dashboard: refresh the counters from /admin/status.json every 10 s. */
(function () {
  "use strict";
  function tick() {
    fetch("/admin/status.json", { cache: "no-store" }).then(function (r) { return r.ok ? r.json() : null; })
      .then(function (d) {
        if (!d) { return; }
        var els = document.querySelectorAll("[data-k]");
        for (var i = 0; i < els.length; i++) {
          var v = d; els[i].getAttribute("data-k").split(".").forEach(function (k) { v = v == null ? v : v[k]; });
          if (v != null) { els[i].textContent = v; }
        }
      }).catch(function () {});
  }
  setInterval(tick, 10000);
})();
