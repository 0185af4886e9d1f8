/* Dashboard: every 10 s, fetch the dashboard again and swap in its live part (#live), so counts,
   rates and quality flags are rendered by the same template as on first load. */
(function () {
  "use strict";
  var PERIOD_MS = 10000;
  function tick() {
    fetch(window.location.pathname, { cache: "no-store", credentials: "same-origin" })
      .then(function (r) { return r.ok ? r.text() : null; })
      .then(function (html) {
        var live = document.getElementById("live");
        if (!html || !live) { return; }
        var fresh = new DOMParser().parseFromString(html, "text/html").getElementById("live");
        if (fresh) {
          live.innerHTML = fresh.innerHTML;
        } else {  /* logged out meanwhile: the fetch landed on the login page */
          document.getElementById("refreshed").textContent = "Not refreshed: log in again to see live figures.";
        }
      }).catch(function () {});
  }
  setInterval(tick, PERIOD_MS);
})();
