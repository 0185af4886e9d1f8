/* gesturelab participant page: drives the steps through the JSON API (no inline script: CSP). */
(function () {
  "use strict";
  var LS = "gesturelab.run";
  var $ = function (id) { return document.getElementById(id); };
  var params = new URLSearchParams(location.search);
  var ext = params.get("PROLIFIC_PID") || params.get("participant") || null;
  var studyExt = params.get("STUDY_ID"), sessionExt = params.get("SESSION_ID");
  var run = null;
  try { run = JSON.parse(localStorage.getItem(LS) || "null"); } catch (e) { run = null; }
  if (run && ext && run.ext !== ext) { run = null; }
  var study = null, trial = null, t = null, prefetched = [];

  function save() { localStorage.setItem(LS, JSON.stringify(run)); }
  function show(step) {
    var steps = document.querySelectorAll("section.step");
    for (var i = 0; i < steps.length; i++) { steps[i].hidden = steps[i].id !== "step-" + step; }
    document.body.setAttribute("data-step", step);
  }
  function message(text) { $("message-text").textContent = text; show("message"); }
  function sleep(ms) { return new Promise(function (r) { setTimeout(r, ms); }); }

  function api(method, path, body) {
    var headers = { "Accept": "application/json" };
    if (body !== undefined) { headers["Content-Type"] = "application/json"; }
    if (run && run.token) { headers["Authorization"] = "Bearer " + run.token; }
    return fetch(path, { method: method, headers: headers, cache: "no-store",
                         body: body === undefined ? undefined : JSON.stringify(body) })
      .then(function (r) {
        return r.json().catch(function () { return {}; }).then(function (data) {
          if (!r.ok) { var err = new Error(data.detail || r.statusText); err.status = r.status; err.data = data; throw err; }
          data._status = r.status; return data;
        });
      });
  }
  /* Answers must never be lost: retry network failures and server errors (the API is
     idempotent), not 4xx; `retryable` narrows that where a retry is not safe. */
  function persist(method, path, body, retryable) {
    var attempt = 0;
    function go() {
      return api(method, path, body).catch(function (e) {
        if (e.status && e.status < 500) { throw e; }
        if (retryable && !retryable(e)) { throw e; }
        attempt += 1;
        if (attempt > 8) { throw e; }
        return sleep(Math.min(4000, 250 * Math.pow(2, attempt))).then(go);
      });
    }
    return go();
  }

  function start() {
    api("GET", "/api/v1/study").then(function (s) {
      study = s;
      if (run && run.pid) { return resume(); }
      if (s.paused) { return message("The study is paused at the moment. Please come back later."); }
      show("consent");
    }).catch(function (e) { message("The study could not be loaded: " + e.message); });
  }

  function resume() {
    var step = run.step || "demographics";
    if (step === "demographics") { show("demographics"); }
    else if (step === "instructions") { showInstructions(); }
    else { loadNext(); }
  }

  $("consent-form").addEventListener("submit", function (ev) {
    ev.preventDefault();
    if (!$("consent-box").checked) { return; }
    $("consent-go").disabled = true;
    var body = { consent: true };
    if (ext) { body.external_id = ext; }
    if (studyExt) { body.study_id = studyExt; }
    if (sessionExt) { body.session_id = sessionExt; }
    /* Joining is retried only when the server said "busy" (it stored nothing): after a lost
       reply a retry would meet the run it had made, and paused or full are answers. */
    persist("POST", "/api/v1/participants", body, function (e) {
      return e.status === 503 && e.data && e.data.error === "busy";
    }).then(function (d) {
      run = { pid: d.participant_id, token: d.token, ext: ext, step: "demographics" };
      save();
      show("demographics");
    }).catch(function (e) {
      $("consent-go").disabled = false;
      message(e.status === 409 ? "You have already started this study in another browser. Please continue there."
              : e.status === 503 ? "The study is not accepting participants right now: " + e.message
              : "Something went wrong: " + e.message);
    });
  });

  $("demo-form").addEventListener("submit", function (ev) {
    ev.preventDefault();
    var f = ev.target, body = {};
    if (f.age.value) { body.age = parseInt(f.age.value, 10); }
    ["gender", "handedness", "device"].forEach(function (k) { if (f[k].value) { body[k] = f[k].value; } });
    body.screen_width = window.screen.width; body.screen_height = window.screen.height;
    persist("POST", "/api/v1/participants/" + run.pid + "/demographics", body).then(function () {
      run.step = "instructions"; save(); showInstructions();
    }).catch(function (e) { alert("Please check your answers: " + e.message); });
  });

  function showInstructions() {
    var box = $("examples");
    box.textContent = "";
    Object.keys(study.examples).forEach(function (dim) {
      var ex = study.examples[dim];
      var fig = document.createElement("figure"); fig.className = "example";
      var cap = document.createElement("figcaption");
      cap.textContent = study.explanations[dim] + " Example: compared to A, in B the movements are \u201c" + ex.label + "\u201d.";
      var row = document.createElement("div"); row.className = "pair";
      ex.clips.forEach(function (c) {
        var w = document.createElement("div"); w.className = "mini";
        var v = document.createElement("video");
        v.muted = true; v.loop = true; v.autoplay = true; v.playsInline = true; v.preload = "metadata";
        if (c.poster) { v.poster = c.poster; }
        v.src = c.url;
        var l = document.createElement("span"); l.textContent = c.role;
        w.appendChild(l); w.appendChild(v); row.appendChild(w);
      });
      fig.appendChild(cap); fig.appendChild(row); box.appendChild(fig);
    });
    show("instructions");
  }
  $("instructions-go").addEventListener("click", function () {
    run.step = "trials"; save();
    var vids = $("examples").querySelectorAll("video");
    for (var i = 0; i < vids.length; i++) { vids[i].pause(); }
    loadNext();
  });

  function loadNext() {
    persist("GET", "/api/v1/participants/" + run.pid + "/next").then(function (d) {
      if (d.done) {
        if (!run.qdone) { show("questionnaire"); return; }
        $("completion-code").textContent = d.completion_code;
        if (d.redirect_url) {
          $("redirect-link").href = d.redirect_url; $("redirect").hidden = false;
          setTimeout(function () { location.href = d.redirect_url; }, 5000);
        }
        $("progress").hidden = true;
        show("done"); return;
      }
      setupTrial(d.trial);
    }).catch(function (e) {
      if (e.status === 401 || e.status === 403 || e.status === 404) { localStorage.removeItem(LS); run = null; }
      message("Something went wrong: " + e.message + ". Please reload the page.");
    });
  }

  function setOptions(enabled) {
    var bs = $("options").querySelectorAll("button.option");
    for (var i = 0; i < bs.length; i++) { bs[i].disabled = !enabled; }
  }

  function progress(tr) {
    var practice = tr.kind === "practice";
    var nTest = tr.total - tr.practice_total, i = tr.index - tr.practice_total;
    $("progress").hidden = false;
    if (practice) {
      $("trial-kind").textContent = "Practice " + (tr.index + 1) + " of " + tr.practice_total;
      $("progress-bar").style.width = "0%";
      $("progress-text").textContent = "practice";
    } else {
      $("trial-kind").textContent = "Trial " + (i + 1) + " of " + nTest;
      $("progress-bar").style.width = Math.round(100 * i / Math.max(1, nTest)) + "%";
      $("progress-text").textContent = (i + 1) + " / " + nTest;
    }
  }

  function setupTrial(tr) {
    trial = tr;
    var narrow = window.matchMedia("(max-width: 700px)").matches;
    var byRole = {}; tr.clips.forEach(function (c) { byRole[c.role] = c; });
    var leftRole = tr.left_role || "A", rightRole = leftRole === "A" ? "B" : "A";
    var vl = $("video-left"), vr = $("video-right");
    t = { narrow: narrow, roles: { left: leftRole, right: rightRole }, video: {}, ended: {}, replays: { A: 0, B: 0 },
          blur: 0, enabledAt: null, sent: false, started: false };
    t.video[leftRole] = vl; t.video[rightRole] = vr;
    $("cap-left").textContent = leftRole; $("cap-right").textContent = rightRole;
    document.body.setAttribute("data-left-role", leftRole);
    document.body.setAttribute("data-trial", tr.trial_id);
    document.body.setAttribute("data-kind", tr.kind);
    document.body.removeAttribute("data-answerable");
    progress(tr);
    var att = $("attention-text");
    if (tr.attention) { att.textContent = tr.attention.text; att.hidden = false; } else { att.hidden = true; }
    setOptions(false);
    $("replay").disabled = true;
    $("replays-left").textContent = tr.replay_limit;
    $("watch-hint").hidden = !tr.must_watch;
    [vl, vr].forEach(function (v) { v.pause(); v.removeAttribute("src"); v.removeAttribute("poster"); v.load(); });
    if (byRole[leftRole].poster) { vl.poster = byRole[leftRole].poster; }
    if (byRole[rightRole].poster) { vr.poster = byRole[rightRole].poster; }
    vl.src = byRole[leftRole].url; vr.src = byRole[rightRole].url;
    show("trial");
    playClips();
    prefetch(tr.prefetch || []);
  }

  function prefetch(urls) {
    prefetched.forEach(function (v) { v.removeAttribute("src"); v.load(); });
    prefetched = urls.map(function (u) {
      var v = document.createElement("video"); v.preload = "auto"; v.muted = true; v.src = u; return v;
    });
  }

  function whenReady(v) {
    return new Promise(function (res) {
      if (v.readyState >= 3) { res(); return; }
      var done = function () { v.removeEventListener("canplay", done); res(); };
      v.addEventListener("canplay", done);
    });
  }

  function playOne(v) {
    v.currentTime = 0;
    var p = v.play();
    return p && p.catch ? p.catch(function () {}) : Promise.resolve();
  }

  function playClips() {
    var tt = t;
    var first = tt.video[tt.roles.left], second = tt.video[tt.roles.right];
    Promise.all([whenReady(first), whenReady(second)]).then(function () {
      if (tt !== t) { return; }
      tt.started = true;
      if (tt.narrow) {
        playOne(first);
        first.onended = function () { onEnded(tt, tt.roles.left); if (tt === t) { playOne(second); } };
        second.onended = function () { onEnded(tt, tt.roles.right); };
      } else {
        first.onended = function () { onEnded(tt, tt.roles.left); };
        second.onended = function () { onEnded(tt, tt.roles.right); };
        playOne(first); playOne(second);
      }
    });
    if (!trial.must_watch) { enableAnswer(); }
  }

  function onEnded(tt, role) {
    if (tt !== t) { return; }
    tt.ended[role] = true;
    if (tt.ended.A && tt.ended.B) {
      enableAnswer();
      var left = trial.replay_limit - Math.max(tt.replays.A, tt.replays.B);
      $("replays-left").textContent = left;
      $("replay").disabled = left <= 0;
    }
  }

  function enableAnswer() {
    if (t.enabledAt === null) { t.enabledAt = performance.now(); }
    setOptions(true);
    document.body.setAttribute("data-answerable", "1");
  }

  $("replay").addEventListener("click", function () {
    if (Math.max(t.replays.A, t.replays.B) >= trial.replay_limit) { return; }
    t.replays.A += 1; t.replays.B += 1;
    t.ended = {};
    $("replay").disabled = true;
    playClips();
  });

  function coverage(v) {
    var d = v.duration, s = 0;
    if (!d || !isFinite(d)) { return 0; }
    for (var i = 0; i < v.played.length; i++) { s += v.played.end(i) - v.played.start(i); }
    return Math.min(1, s / d);
  }

  function answer(dim, dir) {
    if (!t || t.sent || t.enabledAt === null) { return; }
    t.sent = true;
    setOptions(false);
    document.body.removeAttribute("data-answerable");
    var a = t.video.A, b = t.video.B;
    var da = a.duration || 0, db = b.duration || 0;
    var cov = (da + db) > 0 ? (coverage(a) * da + coverage(b) * db) / (da + db) : 0;
    var body = { dimension: dim, direction: dir, rt_ms: Math.max(0, Math.round(performance.now() - t.enabledAt)),
                 replays_a: t.replays.A, replays_b: t.replays.B, watch_coverage: Math.round(cov * 1000) / 1000,
                 blur_count: t.blur, screen_width: window.innerWidth, screen_height: window.innerHeight };
    var tr = trial;
    persist("POST", "/api/v1/trials/" + tr.trial_id + "/response", body).then(function (d) {
      if (d.feedback) {
        $("feedback-text").textContent = d.feedback.correct ? "Correct!"
          : "Not quite: the right answer was \u201c" + d.feedback.expected.label + "\u201d.";
        $("feedback-text").className = "feedback " + (d.feedback.correct ? "good" : "bad");
        show("feedback");
        $("feedback-go").focus();
      } else { loadNext(); }
    }).catch(function (e) {
      if (e.status === 409) { loadNext(); return; }
      t.sent = false; setOptions(true);
      alert("Your answer could not be saved (" + e.message + "). Please try again.");
    });
  }

  $("options").addEventListener("click", function (ev) {
    var btn = ev.target.closest("button.option");
    if (!btn || btn.disabled) { return; }
    var dim = btn.getAttribute("data-dimension") || null;
    var dir = btn.getAttribute("data-direction");
    answer(dim, dir ? parseInt(dir, 10) : null);
  });
  document.addEventListener("keydown", function (ev) {
    if (ev.ctrlKey || ev.metaKey || ev.altKey) { return; }
    var step = document.body.getAttribute("data-step");
    if (step === "feedback" && (ev.key === "Enter" || ev.key === " ")) { ev.preventDefault(); $("feedback-go").click(); return; }
    if (step !== "trial" || !t || t.enabledAt === null) { return; }
    var btn = $("options").querySelector('button.option[data-key="' + ev.key.toLowerCase() + '"]');
    if (btn && !btn.disabled) { ev.preventDefault(); btn.click(); }
  });
  window.addEventListener("blur", function () { if (t && document.body.getAttribute("data-step") === "trial") { t.blur += 1; } });
  $("feedback-go").addEventListener("click", loadNext);

  $("video-failed").addEventListener("click", function () {
    if (!trial || (t && t.sent)) { return; }
    t.sent = true;
    persist("POST", "/api/v1/trials/" + trial.trial_id + "/video-failed", { detail: "reported by participant" })
      .then(loadNext).catch(function () { loadNext(); });
  });

  $("q-form").addEventListener("submit", function (ev) {
    ev.preventDefault();
    var f = ev.target, body = {};
    if (f.difficulty.value) { body.difficulty = parseInt(f.difficulty.value, 10); }
    if (f.videos_ok.value) { body.videos_ok = f.videos_ok.value === "true"; }
    if (f.strategy.value) { body.strategy = f.strategy.value; }
    if (f.comments.value) { body.comments = f.comments.value; }
    persist("POST", "/api/v1/participants/" + run.pid + "/questionnaire", body).then(function () {
      run.qdone = true; save(); loadNext();
    }).catch(function (e) { alert("Please check your answers: " + e.message); });
  });

  start();
})();
