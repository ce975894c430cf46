/*
 * The paper's human study (section 5.1, figure 6) as a jsPsych experiment.
 * Written into a site by `publicself experiment build`; reads window.PUBLICSELF_MANIFEST (manifest.js),
 * whose `study` is the study configuration (ppl_publicself/study/config.py).
 *
 * Flow (forward only): participant id (from the URL, else typed in) -> consent (declining ends it)
 * -> instructions with the paper's points (i)-(iv) and the whole field -> comprehension questions
 * (all right to go on; after a wrong try the instructions again, at most `attempts` tries) -> a
 * practice episode -> every episode, in an order shuffled from a recorded seed: its frames
 * preloaded, its start frame, then one trial per frame (step t = 0..T-1, the model's posterior
 * row t) with a 0-100 slider that must be touched, and may be answered only once the frame is
 * shown and `min_ms_per_frame` has passed -> end questions -> debrief -> completion (redirect to
 * the configured URL, or the code shown).
 *
 * Nothing lost, nothing repeated:
 *  - served by `publicself experiment serve` (GET api/health answers): every trial and session
 *    event goes into a queue kept in localStorage and is POSTed until the server acknowledges it;
 *    while it cannot be, a status line says so and the participant goes on;
 *  - a reload resumes where the participant was: the same seed and order, the stages passed and
 *    the frames answered (from localStorage, and from the server's GET api/progress);
 *  - anywhere else (a static host, file://): a tidy CSV is saved at the end.
 *
 *  - inside JATOS (a URL with /publix/): jatos.js is loaded, and every trial and event is appended
 *    to the result data as a JSON line (jatos.appendResultData), through the same queue; the end
 *    is jatos.endStudyAndRedirect(completion URL) or jatos.endStudy.
 *
 * URL parameters: PROLIFIC_PID, participant, participant_id, workerId (or JATOS's
 * jatos.urlQueryParameters) give the participant id; STUDY_ID and SESSION_ID (Prolific) are
 * recorded with the consent; seed=N fixes the order seed (else drawn, or the stored one).
 * window.publicselfStatus reports progress (mode, participant, seed, order, sent, unsent, done).
 */
(function () {
  "use strict";

  var M = window.PUBLICSELF_MANIFEST;
  var S = (M && M.study) || {};
  var ID_KEYS = ["PROLIFIC_PID", "participant", "participant_id", "workerId", "PARTICIPANT_ID"];
  var CSV_COLUMNS = ["participant", "episode", "step", "p_apple", "rt_ms", "order", "order_seed",
    "started_at", "answered_at", "received_at", "source"];
  var status = window.publicselfStatus = {
    mode: null, participant: null, id_source: null, seed: null, order: null, resumed: false,
    answered: 0, sent: 0, sent_practice: 0, sent_events: 0, refused: [], unsent: 0, waiting: false,
    comprehension_failures: 0, stage: "start", done: false, saved_csv: null, redirect: null
  };
  var state = null;   // what survives a reload (localStorage): seed, stages passed, frames answered, queue
  var storeKey = null;
  var blurred = 0;

  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c];
    });
  }
  function paras(list) { return (list || []).map(function (p) { return "<p>" + esc(p) + "</p>"; }).join(""); }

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
  function goodId(v) {
    return typeof v === "string" && v.trim().length >= 1 && v.trim().length <= 128 && !/[\u0000-\u001f\u007f]/.test(v);
  }
  function seedFrom(params) {
    var s = params.seed;
    if (s !== undefined && /^\d{1,10}$/.test(s) && Number(s) <= 4294967295) return Number(s);
    var a = new Uint32Array(1);
    window.crypto.getRandomValues(a);
    return a[0];
  }

  // ------------------------------------------------------------------ what survives a reload
  function save() {
    if (!storeKey) return;
    try { window.localStorage.setItem(storeKey, JSON.stringify(state)); } catch (e) { /* storage off: no resume */ }
  }
  function load(key) {
    try { return JSON.parse(window.localStorage.getItem(key) || "null"); } catch (e) { return null; }
  }
  function frameKey(ep, step) { return ep + "#" + step; }

  // ------------------------------------------------------------------ the server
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
  function serverProgress(participant) {
    return fetch("api/progress?participant=" + encodeURIComponent(participant), {cache: "no-store"})
      .then(function (r) { return r.ok ? r.json() : null; })
      .catch(function () { return null; });
  }
  function sleep(ms) { return new Promise(function (r) { setTimeout(r, ms); }); }

  // The queue: every item is {url, body, kind}; an item leaves it when the server answers 200
  // (stored, or an idempotent repeat) or refuses it (4xx, recorded in status.refused).
  var flushing = null;
  function showStatus() {
    var el = document.getElementById("ps-status");
    if (!el) {
      el = document.createElement("div");
      el.id = "ps-status";
      el.setAttribute("role", "status");
      document.body.appendChild(el);
    }
    status.unsent = state ? state.queue.length : 0;
    if ((status.mode !== "server" && status.mode !== "jatos") || status.unsent === 0) {
      el.textContent = ""; el.className = "";
    } else if (status.waiting) {
      el.textContent = "The connection to the study server is down: " + status.unsent +
        " answer(s) are kept here and will be sent when it is back. Please go on.";
      el.className = "ps-status-down";
    } else {
      el.textContent = "Saving " + status.unsent + " answer(s)\u2026";
      el.className = "ps-status-busy";
    }
  }
  function enqueue(url, body, kind) {
    if (status.mode !== "server" && status.mode !== "jatos") return;
    state.queue.push({url: url, body: body, kind: kind});
    save();
    showStatus();
    flush();
  }
  function flush() {
    if (flushing) return flushing;
    flushing = (function next() {
      showStatus();
      if (!state.queue.length) { flushing = null; status.waiting = false; showStatus(); return Promise.resolve(); }
      var item = state.queue[0];
      var sent = status.mode === "jatos"
        ? window.jatos.appendResultData(JSON.stringify({kind: item.kind, url: item.url, data: item.body}) + "\n")
            .then(function () { return {ok: true, status: 200}; })
        : fetch(item.url, {method: "POST", body: JSON.stringify(item.body), keepalive: true,
                           headers: state.token ? {"Content-Type": "application/json", "X-Session-Token": state.token}
                                                : {"Content-Type": "application/json"}});
      return sent
        .then(function (r) {
          if (r.ok) {
            if (item.kind === "event" && item.body.event === "consent" && r.json) {
              // the session's token comes once, with the first consent: every later write carries it
              return r.json().catch(function () { return {}; }).then(function (j) {
                if (j.token) { state.token = j.token; save(); }
                status.sent_events += 1;
                return true;
              });
            }
            if (item.kind === "practice") status.sent_practice += 1;
            else if (item.kind === "event") status.sent_events += 1;
            else status.sent += 1;
            return true;
          }
          if (r.status >= 400 && r.status < 500) {
            return r.json().catch(function () { return {}; }).then(function (j) {
              status.refused.push({item: item.body, status: r.status, error: j.error || String(r.status)});
              return true;
            });
          }
          throw new Error("HTTP " + r.status);
        })
        .then(function () {
          state.queue.shift(); save(); status.waiting = false;
          return next();
        }, function () {
          status.waiting = true; showStatus();
          return sleep(1500).then(next);
        });
    })();
    return flushing;
  }

  function event(name, data) {
    enqueue("api/session", {participant: status.participant, event: name, data: data}, "event");
  }

  function csvCell(v) {
    if (v === null || v === undefined) return "";
    var s = String(v);
    return /[",\n\r]/.test(s) ? '"' + s.replace(/"/g, '""') + '"' : s;
  }
  function answersCsv() {
    var lines = [CSV_COLUMNS.join(",")];
    state.answers.forEach(function (a) {
      lines.push(CSV_COLUMNS.map(function (c) { return csvCell(c === "source" ? "experiment" : a[c]); }).join(","));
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
  function frameHtml(src, caption, ep, step, rev) {
    var s = M.scale_px_per_cell, a = M.observer_area;
    var w = Math.round((a.x_max - a.x_min) * s), h = Math.round((a.y_max - a.y_min) * s);
    return '<div class="ps-frame" data-episode="' + esc(ep) + '" data-step="' + esc(step) + '"' +
      (rev ? ' data-reversed="1"' : '') + '>' +
      '<div class="ps-caption">' + caption + '</div>' +
      '<img id="ps-img" src="' + esc(src) + '" width="' + w + '" height="' + h + '" alt="the observer\'s view"></div>';
  }

  function consentPage() {
    var c = S.consent;
    return '<div class="ps-text"><h2>' + esc(S.title) + '</h2>' +
      '<p><b>About ' + esc(S.duration_minutes) + ' minutes.</b></p>' + paras(c.paragraphs) + '</div>';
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
      sw("rgb(214,40,48)") + 'apples, ' + sw("rgb(150,190,30)") + 'pears.</p></div>',

      '<div class="ps-text"><h3>Four points to note</h3><ol type="i" id="ps-points">' +
      '<li>There is always one robot, two apples and two pears on the field.</li>' +
      '<li>The robot wants either an apple or a pear: one of the two, nothing else.</li>' +
      '<li>At the beginning of each episode the robot does not know where the fruits are.</li>' +
      '<li>Where the robot and the fruits start is random, and has nothing to do with what the robot wants.</li>' +
      '</ol></div>',

      '<div class="ps-text"><h2>What you do</h2>' +
      '<p>You will watch ' + nEpisodes + ' short episodes, frame by frame, from the observer\'s side: you see only ' +
      'the blue area. When the robot first appears in it, a <b style="color:#c00">red arrow</b> shows where it faces.</p>' +
      '<p>At every frame, answer: <b>' + esc(M.question) + '</b> Move the slider: ' +
      (reversed() ? '0 means it surely wants an apple, 100 that it surely wants a pear'
                  : '0 means it surely wants a pear, 100 that it surely wants an apple') +
      ', 50 that you cannot tell. You must touch the slider before you can go on ' +
      '(if you want to keep 50, click it where it is). There is no going back.</p>' +
      '<p>That is ' + nTrials + ' frames in all. First a few questions on these instructions, then a short ' +
      'practice episode.</p></div>'
    ];
  }

  // A frame's slider is usable once its picture is shown (a picture that failed is fetched again
  // until it comes), and its Continue once the slider was touched and min_ms_per_frame has passed.
  function gateFrame(minMs) {
    var img = document.getElementById("ps-img");
    var slider = document.getElementById("jspsych-html-slider-response-response");
    var next = document.getElementById("jspsych-html-slider-response-next");
    var out = document.getElementById("ps-value");
    var t0 = performance.now(), touched = false, shown = false, tries = 0;
    var update = function () {
      var ready = shown && touched && performance.now() - t0 >= minMs;
      next.disabled = !ready;
      slider.disabled = !shown;
      if (!shown) out.textContent = "Loading the picture\u2026";
      else if (touched) out.textContent = "Your answer: " + slider.value + " (out of 100)";
      else out.textContent = "Move the slider to answer.";
    };
    // after the plugin's own listeners (which enable Continue on a touch): disabled again until ready
    var touch = function () { if (shown) { touched = true; } update(); };
    ["mousedown", "touchstart", "input", "change", "keydown"].forEach(function (ev) {
      slider.addEventListener(ev, touch);
    });
    // and a click that comes too early (a script's, in the same moment) does not count
    next.parentNode.addEventListener("click", function (e) {
      if (e.target === next && !(shown && touched && performance.now() - t0 >= minMs)) {
        e.stopImmediatePropagation(); e.preventDefault(); update();
      }
    }, true);
    var loaded = function () { return img.complete && img.naturalWidth > 0; };
    var retry = function () {
      if (!document.body.contains(img)) return;
      if (loaded()) { shown = true; update(); return; }
      tries += 1;
      img.src = img.getAttribute("src").split("?")[0] + "?retry=" + tries;
      setTimeout(retry, 1500);
    };
    img.addEventListener("load", function () { shown = loaded(); update(); });
    if (loaded()) shown = true; else setTimeout(retry, 1500);
    var timer = setInterval(function () {
      if (!document.body.contains(next)) { clearInterval(timer); return; }
      update();
    }, 100);
    update();
  }

  function reversed() { return !!S.counterbalance_slider && status.seed % 2 === 1; }

  // an attention check: the slider all the way to 100 (at least 90 passes)
  function catchTrial(plugins, i) {
    return {
      type: plugins.slider,
      stimulus: '<div class="ps-text ps-catch" data-target="100"><p><b>Attention check.</b> For this one, please move ' +
                'the slider all the way to the right, to 100.</p></div>',
      labels: ["0", "50", "100"], min: 0, max: 100, slider_start: 50, step: 1, require_movement: true,
      button_label: "Continue", data: {task: "catch"},
      on_finish: function (data) {
        state.caught[i] = data.response >= 90 ? 1 : 0; save();
      }
    };
  }

  function episodeBlock(ep, k, n, practice, plugins) {
    var trials = [];
    var title = practice ? "Practice episode" : "Episode " + k + " of " + n;
    var left = ep.frames.filter(function (f) { return !state.done[frameKey(ep.name, f.step)]; });
    if (!left.length) return trials;
    trials.push({
      type: plugins.preload, images: [ep.start.image].concat(ep.frames.map(function (f) { return f.image; })),
      message: "<p>Loading the next episode\u2026</p>", continue_after_error: true, max_load_time: 60000,
      show_progress_bar: false, data: {task: "preload", episode: ep.name}
    });
    if (left.length === ep.frames.length) {
      var seen = ep.spawn_in_sight ? "The robot has just appeared; the red arrow shows where it faces."
                                   : "The robot is not in sight yet.";
      trials.push({
        type: plugins.button,
        stimulus: frameHtml(ep.start.image, title + " &middot; start", ep.name, "start") +
                  '<p>' + seen + ' Press Start to watch it move.</p>',
        choices: ["Start"],
        data: {task: "episode_start", episode: ep.name, practice: practice}
      });
    }
    left.forEach(function (f) {
      var shownAt = null;
      var rev = reversed();
      trials.push({
        type: plugins.slider,
        stimulus: frameHtml(f.image, title + " &middot; frame " + (f.step + 1) + " of " + ep.n_steps, ep.name, f.step,
                            rev) +
                  '<p class="ps-question">' + esc(M.question) + '</p>',
        labels: rev ? ["0<br>surely an apple", "50<br>cannot tell", "100<br>surely a pear"]
                    : ["0<br>surely a pear", "50<br>cannot tell", "100<br>surely an apple"],
        min: M.slider.min, max: M.slider.max, slider_start: M.slider.start, step: 1,
        require_movement: true,
        button_label: "Continue",
        prompt: '<p class="ps-value" id="ps-value">Move the slider to answer.</p>',
        data: {task: "judgment", episode: ep.name, step: f.step, order: practice ? null : k, practice: practice},
        on_load: function () {
          shownAt = new Date().toISOString();
          gateFrame(S.min_ms_per_frame || 0);
        },
        on_finish: function (data) {
          var trial = {
            participant: status.participant, episode: ep.name, step: f.step,
            p_apple: rev ? (100 - data.response) / 100 : data.response / 100,
            rt_ms: data.rt, order_seed: status.seed, started_at: shownAt, answered_at: new Date().toISOString()
          };
          if (practice) trial.practice = true; else trial.order = k;
          data.p_apple = trial.p_apple;
          state.done[frameKey(ep.name, f.step)] = 1;
          if (!practice) { state.answers.push(trial); status.answered += 1; }
          save();
          enqueue("api/trials", trial, practice ? "practice" : "trial");
        }
      });
    });
    return trials;
  }

  function comprehensionBlock(jsPsych, plugins, nEpisodes) {
    var q = S.comprehension;
    var instructions = {
      type: plugins.instructions, pages: instructionPages(nEpisodes, M.n_trials),
      show_clickable_nav: true, allow_backward: false, allow_keys: false,
      button_label_next: "Continue", data: {task: "instructions"}
    };
    if (!q.questions.length) return [instructions];
    var wrong = false;
    var quiz = {
      type: plugins.multi, preamble: '<div class="ps-text"><h3>A few questions on the instructions</h3></div>',
      questions: q.questions.map(function (x, i) {
        return {prompt: esc(x.prompt), options: x.options.map(esc), required: true, name: "Q" + i, horizontal: true};
      }),
      button_label: "Check my answers", data: {task: "comprehension"},
      on_finish: function (data) {
        wrong = q.questions.some(function (x, i) { return data.response["Q" + i] !== esc(x.options[x.answer]); });
        if (wrong) status.comprehension_failures += 1;
      }
    };
    var again = {
      type: plugins.button, choices: ["Read the instructions again"],
      stimulus: '<div class="ps-text"><p class="ps-note" id="ps-wrong">Some answers were not right. Please read the ' +
                'instructions again; you have ' + '<span id="ps-tries"></span> more tries.</p></div>',
      on_load: function () {
        document.getElementById("ps-tries").textContent = String(q.attempts - status.comprehension_failures);
      },
      data: {task: "comprehension_retry"}
    };
    var loop = {
      timeline: [instructions, quiz, {timeline: [again], conditional_function: function () {
        return wrong && status.comprehension_failures < q.attempts;
      }}],
      loop_function: function () { return wrong && status.comprehension_failures < q.attempts; }
    };
    var verdict = {
      type: plugins.call, func: function () {
        var passed = !wrong;
        event("comprehension", {passed: passed, failures: status.comprehension_failures});
        if (passed) { state.passed = true; save(); return; }
        state.failed = true; save();
        endWith(jsPsych, esc(q.failed));
        return "ended";
      }
    };
    return [loop, verdict];
  }

  function endWith(jsPsych, html) {
    status.stage = "ended";
    var done = function () { status.done = true; };
    (flushing || Promise.resolve()).then(done, done);
    jsPsych.abortExperiment('<div class="ps-text"><p id="ps-final">' + html + '</p></div>');
  }

  function questionsBlock(plugins) {
    var qs = S.questions || [];
    var texts = qs.filter(function (x) { return !x.options; });
    var choices = qs.filter(function (x) { return !!x.options; });
    var got = {};
    var out = [];
    if (texts.length) {
      out.push({type: plugins.text, questions: texts.map(function (x) {
        return {prompt: esc(x.prompt), name: x.name, required: !!x.required};
      }), button_label: "Continue", data: {task: "questions"},
      on_finish: function (d) { Object.keys(d.response).forEach(function (k) { got[k] = String(d.response[k]).slice(0, 2000); }); }});
    }
    if (choices.length) {
      out.push({type: plugins.multi, questions: choices.map(function (x) {
        return {prompt: esc(x.prompt), options: x.options.map(esc), name: x.name, required: !!x.required};
      }), button_label: "Continue", data: {task: "questions"},
      on_finish: function (d) { Object.keys(d.response).forEach(function (k) { got[k] = d.response[k]; }); }});
    }
    if (out.length) {
      out.push({type: plugins.call, func: function () { event("questions", got); state.asked = true; save(); }});
    }
    return out;
  }

  function finish(jsPsych) {
    if (status.stage === "ended") return Promise.resolve();  // declined or failed: nothing more to do
    var el = jsPsych.getDisplayElement();
    status.stage = "finishing";
    if (S.catch_trials) {
      var got = Object.keys(state.caught).map(function (k) { return state.caught[k]; });
      event("catch", {passed: got.reduce(function (a, b) { return a + b; }, 0), of: S.catch_trials});
    }
    event("complete", {answered: status.answered, blurred: blurred});
    el.innerHTML = '<div class="ps-text"><h2>Thank you</h2><p id="ps-final">Saving your answers&hellip;</p></div>';
    var drained = status.mode === "server" || status.mode === "jatos" ? flush() : Promise.resolve();
    return drained.then(function () {
      var p = document.getElementById("ps-final");
      var name = "publicself_" + String(status.participant).replace(/[^A-Za-z0-9_.-]/g, "_") + "_" + status.seed + ".csv";
      var code = S.completion && S.completion.code, url = S.completion && S.completion.url;
      var lost = status.refused.filter(function (r) { return r.item.episode !== undefined; }).length;
      if ((status.mode === "server" || status.mode === "jatos") && lost === 0) {
        p.textContent = "All your answers were received. You may close this page.";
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
      if (code) {
        var c = document.createElement("p");
        c.id = "ps-code";
        c.innerHTML = "Your completion code: <b>" + esc(code) + "</b>";
        p.parentNode.appendChild(c);
      }
      state.finished = true; save();
      status.done = true;
      if (status.mode === "jatos") {  // JATOS ends the study and sends the participant on
        status.redirect = url || null;
        setTimeout(function () {
          if (url) window.jatos.endStudyAndRedirect(url, true, "finished"); else window.jatos.endStudy(true, "finished");
        }, 1500);
        return;
      }
      if (url) {
        status.redirect = url;
        setTimeout(function () { window.location.assign(url); }, 1500);
      }
    });
  }

  function run(params) {
    var jsPsych = initJsPsych({show_progress_bar: true, auto_update_progress_bar: true,
                               on_finish: function () { finish(jsPsych); }});
    jsPsych.data.addProperties({order_seed: status.seed});
    var plugins = {slider: jsPsychHtmlSliderResponse, button: jsPsychHtmlButtonResponse, preload: jsPsychPreload,
                   multi: jsPsychSurveyMultiChoice, text: jsPsychSurveyText, instructions: jsPsychInstructions,
                   call: callFunction()};
    var names = M.episodes.map(function (e) { return e.name; });
    var byName = {};
    M.episodes.forEach(function (e) { byName[e.name] = e; });
    status.order = shuffled(names, status.seed);
    var timeline = [];
    var over = state.failed ? S.comprehension.failed : state.declined ? S.consent.declined :
      state.finished ? "You have finished the study. Thank you." : null;
    if (over) {  // a reload after the end: the same end again
      status.stage = "ended"; status.done = true;
      document.body.innerHTML = '<div class="ps-text"><p id="ps-final">' + esc(over) + '</p></div>';
      if (state.finished && S.completion && S.completion.code) {
        document.body.innerHTML += '<p id="ps-code">Your completion code: <b>' + esc(S.completion.code) + '</b></p>';
      }
      return;
    }
    if (!state.consented) {
      timeline.push({
        type: plugins.button, stimulus: consentPage(), choices: [S.consent.agree, S.consent.decline],
        data: {task: "consent"},
        on_finish: function (d) {
          if (d.response === 0) {
            state.consented = true; save();
            event("consent", {agreed: true, study_id: params.STUDY_ID || null, session_id: params.SESSION_ID || null,
                              prolific_pid: params.PROLIFIC_PID || null, id_source: status.id_source,
                              user_agent: navigator.userAgent.slice(0, 500), slider_reversed: reversed(),
                              screen: [window.screen.width, window.screen.height]});
          } else {
            state.declined = true; save();
            event("declined", {});
            endWith(jsPsych, esc(S.consent.declined));
          }
        }
      });
    }
    if (!state.passed) timeline = timeline.concat(comprehensionBlock(jsPsych, plugins, names.length));
    var practiceLeft = M.practice.frames.some(function (f) { return !state.done[frameKey(M.practice.name, f.step)]; });
    if (practiceLeft) {
      timeline.push({type: plugins.button, choices: ["Start the practice"],
                     stimulus: '<div class="ps-text"><p>First a practice episode: answer as you will in the study. ' +
                               'Its answers are not used.</p></div>', data: {task: "practice_intro"}});
      timeline = timeline.concat(episodeBlock(M.practice, 0, 0, true, plugins));
      timeline.push({type: plugins.button, choices: ["Begin"],
                     stimulus: '<div class="ps-text"><p>That was the practice. Now the ' + names.length +
                               ' episodes of the study begin.</p></div>', data: {task: "study_intro"}});
    } else if (status.resumed) {
      var left = M.n_trials - status.answered;
      timeline.push({type: plugins.button, choices: ["Go on"], data: {task: "resume"},
                     stimulus: '<div class="ps-text"><p id="ps-resume">Welcome back. You had answered ' + status.answered +
                               ' of ' + M.n_trials + ' frames; the study goes on where you were (' + left +
                               ' to go).</p></div>'});
    }
    // the attention checks: at the start of episodes drawn from the seed (never the first)
    var nCatch = S.catch_trials || 0;
    var catchAt = shuffled(names.map(function (_, i) { return i; }).slice(1), (status.seed ^ 0x5bd1e995) >>> 0)
      .slice(0, nCatch);
    status.order.forEach(function (name, i) {
      var block = episodeBlock(byName[name], i + 1, names.length, false, plugins);
      var c = catchAt.indexOf(i);
      if (c >= 0 && block.length && state.caught[c] === undefined) block.splice(1, 0, catchTrial(plugins, c));
      timeline = timeline.concat(block);
    });
    status.catch_trials = nCatch;
    if (!state.asked) timeline = timeline.concat(questionsBlock(plugins));
    if ((S.debrief || []).length) {
      timeline.push({type: plugins.button, choices: ["Finish"], data: {task: "debrief"},
                     stimulus: '<div class="ps-text"><h2>About this study</h2>' + paras(S.debrief) + '</div>'});
    }
    status.stage = "running";
    // forward only: the browser's back button does not leave the experiment
    history.pushState(null, "", window.location.href);
    window.addEventListener("popstate", function () { history.pushState(null, "", window.location.href); });
    window.addEventListener("beforeunload", function (e) { if (!status.done) { e.preventDefault(); e.returnValue = ""; } });
    window.addEventListener("blur", function () { if (status.stage === "running") blurred += 1; });
    jsPsych.run(timeline);
  }

  // a trial that runs a function and ends at once (unless the function ended the experiment)
  function callFunction() {
    function Call(jsPsych) { this.jsPsych = jsPsych; }
    Call.info = {name: "publicself-call", version: "1", data: {},
                 parameters: {func: {type: jsPsychModule.ParameterType.FUNCTION, default: undefined}}};
    Call.prototype.trial = function (display, trial) {
      display.innerHTML = "";
      if (trial.func() !== "ended") this.jsPsych.finishTrial({});
    };
    return Call;
  }

  function askId(then) {
    var el = document.body;
    el.innerHTML = '<div class="ps-text ps-id"><p>Please type your participant id (as the experimenter gave it ' +
      'to you).</p><input id="ps-id-input" maxlength="128" autocomplete="off"> ' +
      '<button id="ps-id-ok" disabled>Continue</button></div>';
    var input = document.getElementById("ps-id-input"), ok = document.getElementById("ps-id-ok");
    input.addEventListener("input", function () { ok.disabled = !goodId(input.value); });
    ok.addEventListener("click", function () {
      var v = input.value.trim().replace(/[\u0000-\u001f\u007f]/g, "");
      el.innerHTML = "";
      then(v, "typed");
    });
  }

  function begin(participant, source, params) {
    status.participant = participant;
    status.id_source = source;
    storeKey = "publicself:" + M.episodes.map(function (e) { return e.name; }).join(",") + ":" + participant;
    state = load(storeKey);
    var known = !!state;
    if (!state) state = {seed: null, consented: false, passed: false, done: {}, answers: [], queue: []};
    if (!state.caught) state.caught = {};
    var fromServer = status.mode === "server" ? serverProgress(participant) : Promise.resolve(null);
    fromServer.then(function (prog) {
      if (prog && prog.ok && prog.session_open && !state.token) {  // opened in another browser: its token is there
        status.mode = "elsewhere"; status.done = true;
        document.body.innerHTML = '<div class="ps-text"><p id="ps-final">This study was started in another browser ' +
          'or window. Please go on there (this page cannot add to it).</p></div>';
        return;
      }
      if (prog && prog.ok) {
        prog.trials.forEach(function (t) { state.done[frameKey(t[0], t[1])] = 1; });
        prog.practice.forEach(function (t) { state.done[frameKey(t[0], t[1])] = 1; });
        if (prog.events.consent) state.consented = true;
        if (prog.events.declined) state.declined = true;
        if (prog.events.comprehension) { state.passed = !!prog.events.comprehension.passed; state.failed = !state.passed; }
        if (prog.events.questions) state.asked = true;
        if (prog.order_seed !== null && prog.order_seed !== undefined) state.seed = prog.order_seed;
        known = known || prog.trials.length > 0 || !!prog.events.consent;
      }
      if (state.seed === null || state.seed === undefined) state.seed = seedFrom(params);
      status.seed = state.seed;
      status.resumed = known;
      status.answered = M.episodes.reduce(function (n, e) {
        return n + e.frames.filter(function (f) { return state.done[frameKey(e.name, f.step)]; }).length;
      }, 0);
      save();
      if (state.queue.length) flush();
      run(params);
    });
  }

  function start() {
    if (!M) {
      document.body.textContent = "manifest.js is missing: rebuild the site with `publicself experiment build`.";
      return;
    }
    var params = urlParams();
    var inJatos = window.jatos && typeof window.jatos.appendResultData === "function";
    (inJatos ? Promise.resolve(false) : detectServer()).then(function (server) {
      status.mode = inJatos ? "jatos" : server ? "server" : "offline";
      var idKey = ID_KEYS.filter(function (k) { return goodId(params[k]); })[0];
      if (idKey) begin(params[idKey].trim(), idKey, params);
      else askId(function (v, src) { begin(v, src, params); });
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
