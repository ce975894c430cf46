/*
 * The paper's human study (section 5.1, figure 6) as a jsPsych experiment.
 * Written into a site by `publicself experiment build`; reads window.PUBLICSELF_MANIFEST (manifest.js).
 *
 * Flow (forward only): participant id (from the URL, else typed in) -> instructions with the
 * paper's points (i)-(iv) and the whole field -> a practice episode -> every episode, in an order
 * shuffled from a recorded seed, as: its start frame, then one trial per frame (step t = 0..T-1,
 * the model's posterior row t) with a 0-100 slider that must be touched before "Continue".
 *
 * Where the answers go:
 *  - served by `publicself experiment serve` (GET api/health answers): each trial is POSTed to
 *    api/trials as it is answered (retried a few times), practice trials with practice: true;
 *  - anywhere else (a static host, a platform, file://): a tidy CSV is saved at the end
 *    (also saved there if the server refused or never acknowledged a trial).
 *
 * URL parameters: PROLIFIC_PID, participant, participant_id, workerId (or JATOS's
 * jatos.urlQueryParameters) give the participant id; seed=N fixes the order seed (else drawn).
 * window.publicselfStatus reports progress (mode, participant, seed, order, sent, done).
 */
(function () {
  "use strict";

  var M = window.PUBLICSELF_MANIFEST;
  var ID_KEYS = ["PROLIFIC_PID", "participant", "participant_id", "workerId", "PARTICIPANT_ID"];
  var CSV_COLUMNS = ["participant", "episode", "step", "p_apple", "rt_ms", "order", "order_seed",
    "started_at", "answered_at", "received_at"];
  var status = window.publicselfStatus = {
    mode: null, participant: null, id_source: null, seed: null, order: null,
    answered: 0, sent: 0, sent_practice: 0, refused: [], unsent: 0, done: false, saved_csv: null
  };
  var answers = [];   // the study's trials (practice excluded), for the CSV
  var pending = [];   // promises of posts in flight

  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c];
    });
  }

  // mulberry32: the same generator as ppl_publicself.study.stimuli.episode_order
  function mulberry32(a) {
    return function () {
      a |= 0; a = a + 0x6D2B79F5 | 0;
      var t = Math.imul(a ^ a >>> 15, 1 | a);
      t = t + Math.imul(t ^ t >>> 7, 61 | t) ^ t;
      return ((t ^ t >>> 14) >>> 0) / 4294967296;
    };
  }
  function shuffled(items, seed) {
    var out = items.slice(), rand = mulberry32(seed);
    for (var i = out.length - 1; i > 0; i--) {
      var j = Math.floor(rand() * (i + 1));
      var x = out[i]; out[i] = out[j]; out[j] = x;
    }
    return out;
  }

  function urlParams() {
    var p = {};
    new URLSearchParams(window.location.search).forEach(function (v, k) { p[k] = v; });
    if (window.jatos && window.jatos.urlQueryParameters) {
      var q = window.jatos.urlQueryParameters;
      Object.keys(q).forEach(function (k) { if (!(k in p)) p[k] = String(q[k]); });
    }
    return p;
  }
  function goodId(v) { return typeof v === "string" && v.trim().length >= 1 && v.trim().length <= 128 && !/[\u0000-\u001f\u007f]/.test(v); }

  function orderSeed(params) {
    var s = params.seed;
    if (s !== undefined && /^\d{1,10}$/.test(s) && Number(s) <= 4294967295) return Number(s);
    var a = new Uint32Array(1);
    window.crypto.getRandomValues(a);
    return a[0];
  }

  function detectServer() {
    if (!/^https?:$/.test(window.location.protocol)) return Promise.resolve(false);
    var ctl = new AbortController();
    var timer = setTimeout(function () { ctl.abort(); }, 3000);
    return fetch("api/health", {cache: "no-store", signal: ctl.signal})
      .then(function (r) { return r.ok ? r.json() : null; })
      .then(function (j) { return !!(j && j.ok === true && j.service === "publicself-lab"); })
      .catch(function () { return false; })
      .finally(function () { clearTimeout(timer); });
  }

  function sleep(ms) { return new Promise(function (r) { setTimeout(r, ms); }); }

  function post(trial) {
    var body = JSON.stringify(trial);
    var attempt = function (i) {
      return fetch("api/trials", {method: "POST", headers: {"Content-Type": "application/json"}, body: body,
                                  keepalive: true})
        .then(function (r) {
          if (r.ok) { if (trial.practice) status.sent_practice += 1; else status.sent += 1; return true; }
          if (r.status >= 400 && r.status < 500) {
            return r.json().catch(function () { return {}; }).then(function (j) {
              status.refused.push({trial: trial, status: r.status, error: j.error || String(r.status)});
              return false;
            });
          }
          throw new Error("HTTP " + r.status);
        })
        .catch(function (e) {
          if (i >= 5) { status.unsent += 1; return false; }
          return sleep(300 * Math.pow(2, i)).then(function () { return attempt(i + 1); });
        });
    };
    var p = attempt(0);
    pending.push(p);
    return p;
  }

  function csvCell(v) {
    if (v === null || v === undefined) return "";
    var s = String(v);
    return /[",\n\r]/.test(s) ? '"' + s.replace(/"/g, '""') + '"' : s;
  }
  function answersCsv() {
    var lines = [CSV_COLUMNS.join(",")];
    answers.forEach(function (a) {
      lines.push(CSV_COLUMNS.map(function (c) { return csvCell(a[c]); }).join(","));
    });
    return lines.join("\n") + "\n";
  }
  function saveCsv(name) {
    var blob = new Blob([answersCsv()], {type: "text/csv"});
    var a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = name;
    a.id = "ps-download";
    a.textContent = "Save the answers again (" + name + ")";
    return a;
  }

  // ------------------------------------------------------------------ screens
  function frameHtml(src, caption, ep, step) {
    var s = M.scale_px_per_cell, a = M.observer_area;
    var w = Math.round((a.x_max - a.x_min) * s), h = Math.round((a.y_max - a.y_min) * s);
    return '<div class="ps-frame" data-episode="' + esc(ep) + '" data-step="' + esc(step) + '">' +
      '<div class="ps-caption">' + caption + '</div>' +
      '<img src="' + esc(src) + '" width="' + w + '" height="' + h + '" alt="the observer\'s view"></div>';
  }

  function instructionPages(nEpisodes, nTrials) {
    var c = M.field;
    var sw = function (color) { return '<span class="ps-swatch" style="background:' + color + '"></span>'; };
    return [
      '<div class="ps-text"><h2>Watching a robot</h2>' +
      '<p>A robot walks in a field with fruit in it. It wants <b>either an apple or a pear</b>, and it walks ' +
      'until it touches a fruit. You watch it from the side: you see only <b>part of the field</b>.</p>' +
      '<img class="ps-field" id="ps-field" src="' + esc(c.image) + '" alt="the whole field from above">' +
      '<p class="ps-legend">The whole field from above. The <b>framed blue area</b> is what you (the observer) can ' +
      'see. ' + sw("rgb(40,80,200)") + 'the robot (the white mark shows where it faces); the ' +
      '<span style="background:rgb(255,214,90);padding:0 0.2em">yellow fan</span> is what the robot can see. ' +
      sw("rgb(214,40,48)") + 'apples, ' + sw("rgb(150,190,30)") + 'pears.</p>' +
      '<h3>Four points to note</h3><ol type="i" id="ps-points">' +
      '<li>There is always one robot, two apples and two pears on the field.</li>' +
      '<li>The robot wants either an apple or a pear: one of the two, nothing else.</li>' +
      '<li>At the beginning of each episode the robot does not know where the fruits are.</li>' +
      '<li>Where the robot and the fruits start is random, and has nothing to do with what the robot wants.</li>' +
      '</ol></div>',

      '<div class="ps-text"><h2>What you do</h2>' +
      '<p>You will watch ' + nEpisodes + ' short episodes, frame by frame, from the observer\'s side: you see only ' +
      'the blue area. When the robot first appears in it, a <b style="color:#c00">red arrow</b> shows where it faces.</p>' +
      '<p>At every frame, answer: <b>' + esc(M.question) + '</b> Move the slider: 0 means it surely wants a pear, ' +
      '100 that it surely wants an apple, 50 that you cannot tell. You must touch the slider before you can go on ' +
      '(if you want to keep 50, click it where it is). There is no going back.</p>' +
      '<p>That is ' + nTrials + ' frames in all. First comes a short practice episode.</p></div>'
    ];
  }

  function episodeBlock(ep, k, n, practice, jsPsych, plugins) {
    var trials = [];
    var title = practice ? "Practice episode" : "Episode " + k + " of " + n;
    var seen = ep.spawn_in_sight ? "The robot has just appeared; the red arrow shows where it faces."
                                 : "The robot is not in sight yet.";
    trials.push({
      type: plugins.button,
      stimulus: frameHtml(ep.start.image, title + " &middot; start", ep.name, "start") +
                '<p>' + seen + ' Press Start to watch it move.</p>',
      choices: ["Start"],
      data: {task: "episode_start", episode: ep.name, practice: practice}
    });
    ep.frames.forEach(function (f) {
      var shownAt = null;
      trials.push({
        type: plugins.slider,
        stimulus: frameHtml(f.image, title + " &middot; frame " + (f.step + 1) + " of " + ep.n_steps, ep.name, f.step) +
                  '<p class="ps-question">' + esc(M.question) + '</p>',
        labels: ["0<br>surely a pear", "50<br>cannot tell", "100<br>surely an apple"],
        min: M.slider.min, max: M.slider.max, slider_start: M.slider.start, step: 1,
        slider_width: Math.round((M.observer_area.x_max - M.observer_area.x_min) * M.scale_px_per_cell),
        require_movement: true,
        button_label: "Continue",
        prompt: '<p class="ps-value" id="ps-value">Move the slider to answer.</p>',
        data: {task: "judgment", episode: ep.name, step: f.step, order: practice ? null : k, practice: practice},
        on_load: function () {
          shownAt = new Date().toISOString();
          var el = document.getElementById("jspsych-html-slider-response-response");
          var out = document.getElementById("ps-value");
          var show = function () { out.textContent = "Your answer: " + el.value + " (out of 100)"; };
          el.addEventListener("input", show);
          el.addEventListener("change", show);
        },
        on_finish: function (data) {
          var trial = {
            participant: status.participant, episode: ep.name, step: f.step, p_apple: data.response / 100,
            rt_ms: data.rt, order_seed: status.seed, started_at: shownAt, answered_at: new Date().toISOString()
          };
          if (practice) trial.practice = true; else trial.order = k;
          data.p_apple = trial.p_apple;
          if (!practice) { answers.push(trial); status.answered += 1; }
          if (status.mode === "server") post(trial);
        }
      });
    });
    return trials;
  }

  function finish(jsPsych) {
    var el = jsPsych.getDisplayElement();
    el.innerHTML = '<div class="ps-text"><h2>Thank you</h2><p id="ps-final">Saving your answers&hellip;</p></div>';
    return Promise.all(pending).then(function () {
      var p = document.getElementById("ps-final");
      var lost = status.refused.length + status.unsent;
      var name = "publicself_" + String(status.participant).replace(/[^A-Za-z0-9_.-]/g, "_") + "_" + status.seed + ".csv";
      if (status.mode === "server" && lost === 0) {
        p.textContent = "All " + status.sent + " of your answers were received. You may close this page.";
      } else {
        var a = saveCsv(name);
        status.saved_csv = name;
        p.innerHTML = (status.mode === "server"
          ? '<span class="ps-note">' + lost + " answers could not be stored on the server.</span> "
          : "") + "Your answers were saved as a file, " + esc(name) + ". Please send it to the experimenter. ";
        p.appendChild(document.createElement("br"));
        p.appendChild(a);
        a.click();
      }
      if (window.jatos && window.jatos.submitResultData) {
        window.jatos.submitResultData(answersCsv()).then(function () { window.jatos.endStudyWithoutRedirect(); });
      }
      status.done = true;
    });
  }

  function run() {
    var params = urlParams();
    status.seed = orderSeed(params);
    var jsPsych = initJsPsych({
      show_progress_bar: true,
      auto_update_progress_bar: true,
      on_finish: function () { finish(jsPsych); }
    });
    jsPsych.data.addProperties({order_seed: status.seed});
    var plugins = {slider: jsPsychHtmlSliderResponse, button: jsPsychHtmlButtonResponse};
    var names = M.episodes.map(function (e) { return e.name; });
    var byName = {};
    M.episodes.forEach(function (e) { byName[e.name] = e; });
    status.order = shuffled(names, status.seed);
    var timeline = [];
    var idKey = ID_KEYS.filter(function (k) { return goodId(params[k]); })[0];
    if (idKey) {
      status.participant = params[idKey].trim();
      status.id_source = idKey;
    } else {
      timeline.push({
        type: jsPsychSurveyText,
        questions: [{prompt: "Please type your participant id (as the experimenter gave it to you).", name: "participant",
                     required: true}],
        button_label: "Continue",
        on_finish: function (data) {
          var v = String(data.response.participant || "").trim().slice(0, 128).replace(/[\u0000-\u001f\u007f]/g, "");
          status.participant = v || ("anonymous-" + status.seed);
          status.id_source = "typed";
        }
      });
    }
    timeline.push({
      type: jsPsychInstructions,
      pages: instructionPages(names.length, M.n_trials),
      show_clickable_nav: true, allow_backward: false, allow_keys: false,
      button_label_next: "Continue", data: {task: "instructions"}
    });
    timeline.push({type: plugins.button, choices: ["Start the practice"],
                   stimulus: '<div class="ps-text"><p>First a practice episode: answer as you will in the study. ' +
                             'Its answers are not used.</p></div>', data: {task: "practice_intro"}});
    timeline = timeline.concat(episodeBlock(M.practice, 0, 0, true, jsPsych, plugins));
    timeline.push({type: plugins.button, choices: ["Begin"],
                   stimulus: '<div class="ps-text"><p>That was the practice. Now the ' + names.length +
                             ' episodes of the study begin.</p></div>', data: {task: "study_intro"}});
    status.order.forEach(function (name, i) {
      timeline = timeline.concat(episodeBlock(byName[name], i + 1, names.length, false, jsPsych, plugins));
    });
    // forward only: the browser's back button does not leave the experiment
    history.pushState(null, "", window.location.href);
    window.addEventListener("popstate", function () { history.pushState(null, "", window.location.href); });
    window.addEventListener("beforeunload", function (e) { if (!status.done) { e.preventDefault(); e.returnValue = ""; } });
    jsPsych.run(timeline);
  }

  function start() {
    if (!M) {
      document.body.textContent = "manifest.js is missing: rebuild the site with `publicself experiment build`.";
      return;
    }
    detectServer().then(function (server) {
      status.mode = server ? "server" : "offline";
      run();
    });
  }

  if (/\/publix\//.test(window.location.pathname)) {  // run inside JATOS: its script gives the URL parameters
    var s = document.createElement("script");
    s.src = "jatos.js";
    s.onload = function () { window.jatos.onLoad(start); };
    s.onerror = start;
    document.head.appendChild(s);
  } else if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", start);
  } else {
    start();
  }
})();
