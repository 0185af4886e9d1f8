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
  /* Every step opens at its top with the focus on its heading: a kept scroll position put a
     phone's clips off-screen, and a kept focus let a stray Space press a stale button. */
  function show(step) {
    var steps = document.querySelectorAll("section.step");
    for (var i = 0; i < steps.length; i++) { steps[i].hidden = steps[i].id !== "step-" + step; }
    document.body.setAttribute("data-step", step);
    window.scrollTo(0, 0);
    focusHeading(step);
  }
  function focusHeading(step) {
    var h = document.querySelector("#step-" + step + " h2[tabindex]");
    if (h) { h.focus({ preventScroll: true }); }
  }
  function message(text, title) {
    $("message-title").textContent = title || "Please note";
    $("message-text").textContent = text; show("message");
  }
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
      showPreflight();
    }).catch(function (e) { message("The study could not be loaded: " + e.message); });
  }

  function resume() {
    var step = run.step || "demographics";
    if (step === "demographics") { show("demographics"); }
    else if (step === "instructions") { showInstructions(); }
    else { loadNext(); }
  }

  /* Pre-flight, before consent and joining: a participant whose device fails the study's rules
     (or whose browser does not play the clips) is told so and never becomes a row, so no design
     place is held for a run that cannot happen. */
  var preflight = null, preflightBlocked = null;
  function deviceInfo() {
    var mq = function (q) { return window.matchMedia(q).matches; };
    var coarse = mq("(pointer: coarse)");
    var pointer = coarse ? "coarse" : mq("(pointer: fine)") ? "fine" : "none";
    var cls = !coarse ? "desktop" : mq("(max-width: 700px)") ? "phone" : mq("(max-width: 1366px)") ? "tablet" : "desktop";
    return { device_class: cls, pointer: pointer, viewport_width: window.innerWidth, viewport_height: window.innerHeight };
  }
  function deviceProblem(info) {
    var sec = $("step-preflight");
    var minW = parseInt(sec.getAttribute("data-min-width"), 10) || 0;
    var minH = parseInt(sec.getAttribute("data-min-height"), 10) || 0;
    if (sec.getAttribute("data-desktop-only") === "1" && info.device_class !== "desktop") {
      return ["device", "This study can only be done on a laptop or desktop computer, not on a phone or tablet. " +
              "Please open the same link on a computer."];
    }
    if (info.viewport_width < minW || info.viewport_height < minH) {
      return ["viewport", "This study needs a browser window of at least " + minW + " \u00d7 " + minH +
              " pixels; yours is " + info.viewport_width + " \u00d7 " + info.viewport_height +
              ". Please enlarge the window (or use a larger screen); the page continues by itself once it fits."];
    }
    return null;
  }
  function showPreflight() {
    var problem = deviceProblem(deviceInfo());
    preflightBlocked = problem ? problem[0] : null;
    if (problem) { message(problem[1], "This device cannot be used"); return; }
    var ex = study.examples[Object.keys(study.examples)[0]];
    var v = $("preflight-video");
    if (ex && !v.getAttribute("src")) {
      v.src = ex.clips[0].url;
      if (ex.clips[0].width) { v.style.maxWidth = ex.clips[0].width + "px"; }  // never upscaled
    }
    $("preflight-play").hidden = !ex;
    $("preflight-ask").hidden = !!ex;
    show("preflight");
  }
  window.addEventListener("resize", function () {
    if (preflightBlocked === "viewport" && document.body.getAttribute("data-step") === "message") { showPreflight(); }
  });
  var pf = { t0: null, firstFrame: null, played: false };
  $("preflight-play").addEventListener("click", function () {
    var v = $("preflight-video");
    pf.t0 = performance.now(); pf.firstFrame = null;
    var first = function () { if (pf.firstFrame === null) { pf.firstFrame = Math.round(performance.now() - pf.t0); } };
    if (v.requestVideoFrameCallback) { v.requestVideoFrameCallback(first); } else { v.addEventListener("playing", first, { once: true }); }
    v.onended = function () { pf.played = true; askPreflight(); };
    v.onerror = askPreflight;
    v.currentTime = 0;
    var p = v.play();
    if (p && p.catch) { p.catch(askPreflight); }
  });
  function askPreflight() {
    $("preflight-ask").hidden = false;
    $("preflight-q").focus({ preventScroll: true });
  }
  $("preflight-yes").addEventListener("click", function () {
    var info = deviceInfo();
    preflight = { clip_played: pf.played, saw_motion: true, device_class: info.device_class, pointer: info.pointer,
                  viewport_width: info.viewport_width, viewport_height: info.viewport_height };
    if (pf.firstFrame !== null) { preflight.first_frame_ms = Math.min(600000, pf.firstFrame); }
    $("preflight-video").pause();
    if (study.sound) { showSoundCheck(); } else { show("consent"); }
  });

  /* Studies with sound: the participant must hear it. A random number of beeps (2-5, made with
     the Web Audio API, so no asset and no visible cue) is played; the count must be answered
     right, with up to three tries (a new count each time). Guessing passes one try in four. */
  var sc = { attempts: 0, count: 0, ctx: null };
  function showSoundCheck() {
    $("sound-ask").hidden = true;
    $("sound-retry").hidden = sc.attempts === 0;
    show("sound");
  }
  $("sound-play").addEventListener("click", function () {
    var AC = window.AudioContext || window.webkitAudioContext;
    if (!AC) {
      message("This study has sound, which this browser cannot play. Please use a recent version of Chrome, " +
              "Firefox, Edge or Safari.", "Sound is needed");
      return;
    }
    sc.ctx = sc.ctx || new AC();
    if (sc.ctx.resume) { sc.ctx.resume(); }
    sc.count = 2 + Math.floor(Math.random() * 4);
    var t0 = sc.ctx.currentTime + 0.3, gap = 0.5;
    for (var i = 0; i < sc.count; i++) {
      var osc = sc.ctx.createOscillator(), gain = sc.ctx.createGain();
      osc.frequency.value = 660;
      gain.gain.setValueAtTime(0, t0 + i * gap);
      gain.gain.linearRampToValueAtTime(0.4, t0 + i * gap + 0.02);
      gain.gain.linearRampToValueAtTime(0, t0 + i * gap + 0.22);
      osc.connect(gain); gain.connect(sc.ctx.destination);
      osc.start(t0 + i * gap); osc.stop(t0 + i * gap + 0.25);
    }
    $("sound-play").disabled = true;
    setTimeout(function () {
      $("sound-play").disabled = false;
      $("sound-ask").hidden = false;
      $("sound-q").focus({ preventScroll: true });
    }, Math.round((0.3 + sc.count * gap + 0.2) * 1000));
  });
  $("sound-choices").addEventListener("click", function (ev) {
    var btn = ev.target.closest("button[data-count]");
    if (!btn || !sc.count) { return; }
    sc.attempts += 1;
    var right = parseInt(btn.getAttribute("data-count"), 10) === sc.count;
    sc.count = 0;
    preflight.audio_attempts = sc.attempts;
    if (right) { preflight.audio_heard = true; show("consent"); return; }
    if (sc.attempts >= 3) {
      preflight.audio_heard = false;
      message("This study has sound, and the sound check did not succeed. Please turn your sound on " +
              "(or use headphones) and reload the page to try again.", "Sound is needed");
      return;
    }
    showSoundCheck();
  });
  $("preflight-no").addEventListener("click", function () {
    $("preflight-video").pause();
    message("The videos of this study do not seem to play in this browser. Please try again with a recent " +
            "version of Chrome, Firefox, Edge or Safari (reload the page to repeat the check).", "The video did not play");
  });

  $("consent-form").addEventListener("submit", function (ev) {
    ev.preventDefault();
    if (!$("consent-box").checked) { return; }
    $("consent-go").disabled = true;
    var body = { consent: true };
    if (ext) { body.external_id = ext; }
    if (studyExt) { body.study_id = studyExt; }
    if (sessionExt) { body.session_id = sessionExt; }
    if (preflight) { body.preflight = preflight; }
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
              : e.status === 422 && e.data && e.data.error === "preflight_failed" ? "This device cannot be used for the study: " + e.message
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

  /* Worked examples, held out from the test: each dimension in both directions ("B is more",
     "B is less"). Only the examples on screen play (a phone decodes a few videos at a time). */
  function exampleRow(ex) {
    var sub = document.createElement("div"); sub.className = "direction";
    var say = document.createElement("p"); say.className = "says";
    say.textContent = "Compared to A, in B the movements are \u201c" + ex.label + "\u201d.";
    var row = document.createElement("div"); row.className = "pair";
    ex.clips.forEach(function (c) {
      var w = document.createElement("div"); w.className = "mini";
      var v = document.createElement("video");
      v.muted = true; v.loop = true; v.playsInline = true; v.preload = "metadata";
      if (c.poster) { v.poster = c.poster; }
      v.src = c.url;
      var l = document.createElement("span"); l.textContent = c.role;
      w.appendChild(l); w.appendChild(v); row.appendChild(w);
    });
    sub.appendChild(say); sub.appendChild(row);
    return sub;
  }
  function showInstructions() {
    var box = $("examples");
    box.textContent = "";
    Object.keys(study.examples).forEach(function (dim) {
      var ex = study.examples[dim];
      var fig = document.createElement("figure"); fig.className = "example";
      fig.setAttribute("data-dimension", dim);
      var cap = document.createElement("figcaption");
      cap.textContent = study.explanations[dim];
      fig.appendChild(cap);
      (ex.both || [ex]).forEach(function (one) { fig.appendChild(exampleRow(one)); });
      box.appendChild(fig);
    });
    var vids = box.querySelectorAll("video");
    if (window.IntersectionObserver) {
      var io = new IntersectionObserver(function (entries) {
        entries.forEach(function (e) {
          if (e.isIntersecting) { var p = e.target.play(); if (p && p.catch) { p.catch(function () {}); } }
          else { e.target.pause(); }
        });
      }, { threshold: 0.25 });
      for (var i = 0; i < vids.length; i++) { io.observe(vids[i]); }
      box._observer = io;
    } else {
      for (var j = 0; j < vids.length; j++) { vids[j].autoplay = true; }
    }
    show("instructions");
  }
  $("instructions-go").addEventListener("click", function () {
    run.step = "trials"; save();
    var box = $("examples"), vids = box.querySelectorAll("video");
    if (box._observer) { box._observer.disconnect(); box._observer = null; }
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
    t = { narrow: narrow, roles: { left: leftRole, right: rightRole }, video: {}, clip: byRole, ended: {},
          replays: { A: 0, B: 0 }, blur: 0, enabledAt: null, shownAt: null, sent: false, started: false,
          watch: { A: newWatch(), B: newWatch() } };
    t.video[leftRole] = vl; t.video[rightRole] = vr;
    $("cap-left").textContent = leftRole; $("cap-right").textContent = rightRole;
    document.body.setAttribute("data-left-role", leftRole);
    document.body.setAttribute("data-trial", tr.trial_id);
    document.body.setAttribute("data-kind", tr.kind);
    document.body.removeAttribute("data-answerable");
    document.body.removeAttribute("data-offscreen");
    progress(tr);
    var att = $("attention-text");
    if (tr.attention) { att.textContent = tr.attention.text; att.hidden = false; } else { att.hidden = true; }
    setOptions(false);
    $("replay").disabled = true; $("replay").hidden = false; $("rewatch").hidden = true;
    closeConfirm(false);
    $("replays-left").textContent = tr.replay_limit;
    $("watch-hint").hidden = !tr.must_watch;
    hint("Watch both videos to the end to answer.");
    [vl, vr].forEach(function (v) { v.pause(); v.removeAttribute("src"); v.removeAttribute("poster"); v.load(); });
    if (byRole[leftRole].poster) { vl.poster = byRole[leftRole].poster; }
    if (byRole[rightRole].poster) { vr.poster = byRole[rightRole].poster; }
    vl.src = byRole[leftRole].url; vr.src = byRole[rightRole].url;
    show("trial");
    t.shownAt = performance.now();
    fitClips();
    playClips();
    prefetch(tr.prefetch || []);
  }

  /* The hint line keeps its place when emptied, so enabling the answers does not move them. */
  function hint(text) {
    var h = $("watch-hint");
    if (text) { h.textContent = text; }
    h.style.visibility = text ? "visible" : "hidden";
  }

  /* One screen: the clips get the height the heading, banner, controls, question and answers
     leave free (measured, so any text length or font fits), at most their native width. */
  function fitClips() {
    if (!t || document.body.getAttribute("data-step") !== "trial") { return; }
    var slots = [["left", $("video-left"), $("slot-left"), $("cap-left")],
                 ["right", $("video-right"), $("slot-right"), $("cap-right")]];
    slots.forEach(function (s) { s[1].style.width = "0px"; s[1].style.height = "0px"; });
    var used = $("main").getBoundingClientRect().height;
    var avail = window.innerHeight - used - 4;
    slots.forEach(function (s) {
      var c = t.clip[t.roles[s[0]]] || {};
      var nw = c.width || s[1].videoWidth || 320, nh = c.height || s[1].videoHeight || 240;
      var capW = t.narrow ? s[3].getBoundingClientRect().width + 8 : 0;
      var capH = s[3].getBoundingClientRect().height;
      var maxH = t.narrow ? avail / 2 + capH : avail;
      var w = Math.min(nw, s[2].clientWidth - capW, Math.max(60, maxH) * nw / nh);
      s[1].style.width = Math.floor(w) + "px";
      s[1].style.height = Math.floor(w * nh / nw) + "px";
    });
  }
  window.addEventListener("resize", fitClips);

  /* Visible playback: a clip counts as seen while >= 75 % of it is in the viewport and the page is
     visible. Playback is measured in media time (currentTime), so stalls and pauses count nothing;
     each interval between two samples takes the visibility it started with. */
  function newWatch() { return { last: null, vis: false, played: 0, seen: 0, best: null }; }
  var inView = {};
  function isVisible(v) { return !!inView[v.id] && document.visibilityState === "visible"; }
  var tracks = "IntersectionObserver" in window;
  function roleOf(v) { return !t ? null : t.video.A === v ? "A" : t.video.B === v ? "B" : null; }
  function sample(role) {
    if (!t) { return; }
    var v = t.video[role], w = t.watch[role], ct = v.currentTime;
    if (w.last !== null) {
      var dt = ct - w.last;
      if (dt > 0 && dt < 5) { w.played += dt; if (w.vis) { w.seen += dt; } }
    }
    w.last = ct; w.vis = isVisible(v);
  }
  if (tracks) {
    var io = new IntersectionObserver(function (entries) {
      entries.forEach(function (e) {
        var role = roleOf(e.target);
        if (role) { sample(role); }
        inView[e.target.id] = e.isIntersecting && e.intersectionRatio >= 0.749;
        if (role) { t.watch[role].vis = isVisible(e.target); }
      });
    }, { threshold: [0, 0.25, 0.5, 0.75, 1] });
    io.observe($("video-left")); io.observe($("video-right"));
  }
  document.addEventListener("visibilitychange", function () { if (t) { sample("A"); sample("B"); } });
  ["video-left", "video-right"].forEach(function (id) {
    $(id).addEventListener("timeupdate", function (ev) { var r = roleOf(ev.target); if (r) { sample(r); } });
  });
  /* The share of a clip's playback that was seen: the best complete playback (the one that let
     the participant answer), else the playback so far; null if the page cannot tell. */
  function visibleShare(role) {
    var w = t.watch[role];
    if (!tracks) { return null; }
    if (w.best !== null) { return w.best; }
    return w.played > 0 ? w.seen / w.played : null;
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
  function frames(n) {
    return new Promise(function (res) {
      var step = function () { if (n-- <= 0) { res(); } else { requestAnimationFrame(step); } };
      step();
    });
  }

  function playOne(tt, role) {
    var v = tt.video[role], w = tt.watch[role];
    v.currentTime = 0;
    w.played = 0; w.seen = 0; w.last = 0; w.vis = isVisible(v);
    var p = v.play();
    return p && p.catch ? p.catch(function () {}) : Promise.resolve();
  }

  function playClips() {
    var tt = t, L = tt.roles.left, R = tt.roles.right;
    var first = tt.video[L], second = tt.video[R];
    [first, second].forEach(function (v) { if (v.ended) { v.currentTime = 0; } });  // no stale "ended"
    // two frames first: the intersection observer reports the just-shown clips' position
    Promise.all([whenReady(first), whenReady(second), frames(2)]).then(function () {
      if (tt !== t) { return; }
      tt.started = true;
      if (tt.narrow) {
        first.onended = function () { onEnded(tt, L); if (tt === t) { playOne(tt, R); } };
        second.onended = function () { onEnded(tt, R); };
        playOne(tt, L);
      } else {
        first.onended = function () { onEnded(tt, L); };
        second.onended = function () { onEnded(tt, R); };
        playOne(tt, L); playOne(tt, R);
      }
    });
    if (!trial.must_watch) { enableAnswer(); }
  }

  function onEnded(tt, role) {
    if (tt !== t) { return; }
    sample(role);
    var w = tt.watch[role];
    if (w.played > 0) { w.best = Math.max(w.best === null ? 0 : w.best, w.seen / w.played); }
    tt.ended[role] = true;
    if (!(tt.ended.A && tt.ended.B)) { return; }
    var seen = !tracks || (tt.watch.A.best >= 0.95 && tt.watch.B.best >= 0.95);
    if (trial.must_watch && !seen && tt.enabledAt === null) {
      // "ended" off-screen is not watched: ask for a re-watch, which is not a replay (no limit)
      document.body.setAttribute("data-offscreen", "1");
      hint("Please watch both videos: one was off-screen. Keep them on the screen and press \u201cWatch again\u201d.");
      $("replay").hidden = true; $("rewatch").hidden = false;
      fitClips();
      return;
    }
    enableAnswer();
    hint("");
    var left = trial.replay_limit - Math.max(tt.replays.A, tt.replays.B);
    $("replays-left").textContent = left;
    $("replay").disabled = left <= 0;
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
  $("rewatch").addEventListener("click", function () {
    document.body.removeAttribute("data-offscreen");
    $("rewatch").hidden = true; $("replay").hidden = false;
    hint("Watch both videos to the end to answer.");
    t.ended = {};
    window.scrollTo(0, 0);
    fitClips();
    focusHeading("trial");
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
    var a = t.video.A, b = t.video.B, now = performance.now();
    var da = a.duration || 0, db = b.duration || 0;
    var cov = (da + db) > 0 ? (coverage(a) * da + coverage(b) * db) / (da + db) : 0;
    var body = { dimension: dim, direction: dir, rt_ms: Math.max(0, Math.round(now - t.enabledAt)),
                 rt_shown_ms: Math.min(3600000, Math.max(0, Math.round(now - t.shownAt))),
                 replays_a: t.replays.A, replays_b: t.replays.B, watch_coverage: Math.round(cov * 1000) / 1000,
                 blur_count: t.blur, screen_width: window.innerWidth, screen_height: window.innerHeight };
    ["A", "B"].forEach(function (role) {
      sample(role);
      var share = visibleShare(role);
      if (share !== null) { body["visible_" + role.toLowerCase()] = Math.round(Math.min(1, share) * 1000) / 1000; }
    });
    var tr = trial;
    persist("POST", "/api/v1/trials/" + tr.trial_id + "/response", body).then(function (d) {
      if (d.feedback) {
        $("feedback-text").textContent = d.feedback.correct ? "Correct!"
          : "Not quite: the right answer was \u201c" + d.feedback.expected.label + "\u201d.";
        $("feedback-text").className = "feedback " + (d.feedback.correct ? "good" : "bad");
        show("feedback");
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
    if (step === "trial" && ev.key === "Escape" && !$("failed-confirm").hidden) { closeConfirm(true); return; }
    if (step !== "trial" || !t || t.enabledAt === null) { return; }
    var btn = $("options").querySelector('button.option[data-key="' + ev.key.toLowerCase() + '"]');
    if (btn && !btn.disabled) { ev.preventDefault(); btn.click(); }
  });
  window.addEventListener("blur", function () { if (t && document.body.getAttribute("data-step") === "trial") { t.blur += 1; } });
  $("feedback-go").addEventListener("click", loadNext);

  /* "The video did not play" skips the trial, so it asks first (inline, not window.confirm), and
     neither it nor the answer keeps the focus: a later Space would otherwise report a failure. */
  function closeConfirm(refocus) {
    $("failed-confirm").hidden = true; $("controls-main").hidden = false;
    if (refocus) { focusHeading("trial"); }
  }
  $("video-failed").addEventListener("click", function () {
    if (!trial || (t && t.sent)) { return; }
    $("controls-main").hidden = true; $("failed-confirm").hidden = false;
    focusHeading("trial");
  });
  $("failed-no").addEventListener("click", function () { closeConfirm(true); });
  $("failed-yes").addEventListener("click", function () {
    closeConfirm(true);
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
