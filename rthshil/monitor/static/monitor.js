// rthshil monitor page: live over Server-Sent Events (/events), or a replay (/api/state, /api/window).
// Units on the wire are SI; the charts show mm for displacements. No external resources.
"use strict";
(function () {
  const WINDOW_S = 10;
  const COLS = ["t", "phase", "trial", "k", "z", "zm", "zad", "e", "f", "fd", "fad", "zref", "fref", "lat", "flags"];
  const PHASES = ["settle", "trial", "return", "done", "touch-off"];
  const $ = (id) => document.getElementById(id);
  const S = { cols: {}, trials: [], status: {}, meta: {}, events: [], samples: 0, mode: "connecting",
              ended: false, updates: 0, fault: false, actions: { enabled: false } };
  let dirty = false;
  let scheduled = false;
  // one render per animation frame, and only when something changed: an idle page costs nothing
  function markDirty() { dirty = true; if (!scheduled) { scheduled = true; requestAnimationFrame(frame); } }

  // a multi-axis run (its meta names the axes): per axis z.a, zm.a, zad.a, e.a, f.a, fd.a
  const AXIS_KEYS = ["z", "zm", "zad", "e", "f", "fd"];
  const ROTATIONS = ["a", "b", "c"];
  function axes() { return (S && S.meta && S.meta.axes) || []; }
  function colNames() {
    const ax = axes();
    if (!ax.length) return COLS;
    const out = ["t", "phase", "trial", "k", "lat", "flags"];
    for (const a of ax) for (const key of AXIS_KEYS) out.push(key + "." + a);
    return out;
  }
  function emptyCols() { const c = {}; for (const n of colNames()) c[n] = []; return c; }
  const mm = (a) => a.map((v) => (v === null ? null : v * 1e3));
  const fmt = (v, d) => (v === null || v === undefined ? "-"
    : (typeof v === "number" ? (Number.isInteger(v) && !d ? String(v) : Number(v).toPrecision(d || 4)) : String(v)));

  // Writes only what differs from what is shown: every write makes the browser lay out and paint.
  function setText(el, text) { if (el.textContent !== text) el.textContent = text; }
  function setVal(id, v, digits) {
    const el = $(id);
    if (!el) return;
    const value = v === null || v === undefined ? "" : String(v);
    if (el.dataset.value !== value) el.dataset.value = value;
    setText(el, typeof v === "number" && digits === 0 ? String(Math.round(v)) : fmt(v, digits));
  }

  // -- charts ------------------------------------------------------------------------------------
  function width(el) { return Math.max(300, el.clientWidth - 4); }
  function strip(id, series, height) {
    const el = $(id);
    const opts = {
      width: width(el.parentElement), height: height || 170, scales: { x: { time: false } },
      legend: { live: false }, cursor: { drag: { x: false, y: false } },
      series: [{ label: "t (s)" }].concat(series.map((s) => ({ label: s[0], stroke: s[1], width: s[2] || 1.5,
                                                                 dash: s[3], spanGaps: false }))),
      axes: [{ label: "robot time (s)" }, {}],
    };
    return new uPlot(opts, [[]].concat(series.map(() => [])), el);
  }
  function pointsChart(id, label, stroke, logY) {
    const el = $(id);
    const opts = {
      width: width(el.parentElement), height: 150, legend: { live: false },
      scales: { x: { time: false }, y: logY ? { distr: 3 } : {} },
      series: [{ label: "trial" }, { label: label, stroke: stroke, width: 1.5, points: { show: true, size: 7 } }],
      axes: [{ label: "trial", incrs: [1, 2, 5, 10, 20, 50, 100] }, {}],
    };
    return new uPlot(opts, [[], []], el);
  }
  const charts = {
    z: strip("chart-z", [["z_ref", "#9aa3b5", 2, [6, 4]], ["z", "#1f4fb3"], ["z'meas", "#d9480f"], ["zad", "#2f9e44", 1]]),
    e: strip("chart-e", [["e_track", "#7b2cbf"]], 120),
    f: strip("chart-f", [["F_ref", "#9aa3b5", 2, [6, 4]], ["F'", "#d9480f"], ["Fd (NPC)", "#2f9e44"], ["F'ad", "#1f4fb3"]]),
    conv: pointsChart("chart-conv", "e_rms_rel", "#1f4fb3", true),
    energy: pointsChart("chart-energy", "NPC energy (J)", "#2f9e44", false),
  };
  const latEl = $("chart-lat");
  charts.lat = new uPlot({
    width: width(latEl.parentElement), height: 120, legend: { live: false }, scales: { x: { time: false } },
    series: [{ label: "latency (us)" }, { label: "replies", stroke: "#1f4fb3", fill: "#1f4fb355",
      paths: uPlot.paths.bars({ size: [0.9, 40] }), points: { show: false } }],
    axes: [{ label: "reply latency bin start (us)" }, {}],
  }, [[], []], latEl);

  // the axes' panels: built when a multi-axis run's meta arrives (the one-axis charts hidden)
  let axisCharts = {};
  let axesShown = "";
  function setupAxes() {
    const ax = axes();
    const key = ax.join(",");
    if (key === axesShown) return;
    axesShown = key;
    const box = $("axes-panels");
    box.textContent = "";
    axisCharts = {};
    for (const id of ["panel-z", "panel-e", "panel-f"]) $(id).hidden = ax.length > 0;
    box.hidden = ax.length === 0;
    for (const a of ax) {
      const rot = ROTATIONS.includes(a);
      const panel = document.createElement("div");
      panel.className = "panel";
      panel.dataset.axis = a;
      panel.innerHTML = "<h2>axis " + a + ": position (" + (rot ? "mrad" : "mm") + ") and force (" +
                        (rot ? "N m" : "N") + ")</h2><div id='chart-axis-" + a + "'></div><div id='chart-axis-f-" + a + "'></div>";
      box.appendChild(panel);
      axisCharts[a] = {
        z: strip("chart-axis-" + a, [[a, "#1f4fb3"], [a + "'meas", "#d9480f"], [a + "ad", "#2f9e44", 1]], 140),
        f: strip("chart-axis-f-" + a, [["F'" + a, "#d9480f"], ["Fd" + a + " (NPC)", "#2f9e44"]], 110),
      };
    }
    S.cols = emptyCols();
  }

  // -- state -------------------------------------------------------------------------------------
  function appendRows(cols) {
    const c = S.cols;
    const names = colNames();
    for (const n of names) {
      if (!c[n]) c[n] = [];
      const src = cols[n] || [];
      for (let i = 0; i < src.length; i++) c[n].push(src[i]);
    }
    const t = c.t;
    if (t.length) {
      const tEnd = t[t.length - 1];
      let cut = 0;
      while (cut < t.length && t[cut] < tEnd - WINDOW_S) cut++;
      if (cut) for (const n of names) c[n].splice(0, cut);
    }
  }

  function reset(doc) {
    S.mode = doc.mode; S.meta = doc.meta || {}; S.status = doc.status || {}; S.trials = doc.trials || [];
    S.events = doc.events || []; S.ended = !!doc.ended; S.actions = doc.actions || { enabled: false };
    setupAxes();
    S.cols = emptyCols();
    appendRows(doc.rows.cols);
    S.samples = doc.rows.total || 0;
    if (doc.replay) setupReplay(doc.replay);
    renderEvents();
    changed.rows = changed.status = changed.trials = true;
    markDirty();
  }

  function onRows(doc) { appendRows(doc.cols); S.samples = doc.total; S.updates++; touch("rows"); }
  function onEvent(e) { S.events.push(e); if (e.kind === "end") S.ended = true; renderEvents(); markDirty(); }

  // -- rendering ---------------------------------------------------------------------------------
  // What changed since the last render: only that is drawn again (a software-rendered page
  // repaints what it touches; the strip charts are the only part that changes 20 times a second).
  const changed = { rows: true, status: true, trials: true };
  function render() {
    const c = S.cols;
    if (changed.rows && axes().length) {
      for (const a of axes()) {
        const ch = axisCharts[a];
        if (!ch) continue;
        ch.z.setData([c.t, mm(c["z." + a] || []), mm(c["zm." + a] || []), mm(c["zad." + a] || [])]);
        ch.f.setData([c.t, c["f." + a] || [], c["fd." + a] || []]);
      }
    } else if (changed.rows) {
      charts.z.setData([c.t, mm(c.zref), mm(c.z), mm(c.zm), mm(c.zad)]);
      charts.e.setData([c.t, mm(c.e)]);
      charts.f.setData([c.t, c.fref, c.f, c.fd, c.fad]);
    }
    if (changed.trials) {
      const kept = S.trials.filter((r) => !r.repeated);
      charts.conv.setData([kept.map((r) => r.trial), kept.map((r) => (r.e_rms_rel > 0 ? r.e_rms_rel : null))]);
      charts.energy.setData([kept.map((r) => r.trial), kept.map((r) => r.npc_energy_j)]);
      setVal("conv-points", kept.filter((r) => r.e_rms_rel > 0).length, 0);
      renderTrials();
    }
    const st = S.status;
    if (changed.status) {
      if (st.latency_counts) {  // the bins up to the last one used
        let last = st.latency_counts.length - 1;
        while (last > 0 && !st.latency_counts[last]) last--;
        charts.lat.setData([st.edges_us.slice(0, last + 2), st.latency_counts.slice(0, last + 2)]);
      }
      renderLink();
    }
    renderHeader();
    changed.rows = changed.status = changed.trials = false;
  }
  function touch(what) { changed[what] = true; markDirty(); }

  let samplesShownAt = 0;
  function renderHeader() {
    const st = S.status, c = S.cols, n = c.t.length;
    const mode = $("mode");
    const faulted = S.events.some((e) => e.kind === "fault");
    setText(mode, S.mode === "replay" ? "REPLAY" : (S.ended ? "ENDED" : (S.mode === "live" ? "LIVE" : S.mode)));
    const cls = "badge " + (faulted ? "fault" : (S.mode === "replay" ? "replay" : (S.ended ? "ended" : "live")));
    if (mode.className !== cls) mode.className = cls;
    setText($("scenario"), S.meta.scenario || "");
    const phase = n ? c.phase[n - 1] : st.phase;
    setText($("phase"), phase === null || phase === undefined ? "-" : (PHASES[phase] || "-"));
    const trial = n ? c.trial[n - 1] : st.trial;
    setVal("trial", trial, 0);
    setVal("trials", S.meta.trials || st.trials, 0);
    const k = n ? c.k[n - 1] : null;
    const cycles = S.meta.trial_cycles || 0;
    const progress = phase === 1 && cycles && k !== null ? Math.min(1, (k + 1) / cycles) : (phase === 3 ? 1 : 0);
    const bar = $("progress");
    if (Math.abs(bar.value - progress) >= 0.01 || (progress === 0) !== (bar.value === 0)) bar.value = progress;
    if ($("held").hidden !== !st.held) $("held").hidden = !st.held;
    const now = performance.now();
    if (S.ended || S.mode === "replay" || now - samplesShownAt > 250) {  // a counter, 4 times a second
      samplesShownAt = now;
      setVal("samples", S.samples, 0);
    }
  }

  function renderLink() {
    const st = S.status;
    setVal("lat-p50", st.latency_p50_us, 0); setVal("lat-p99", st.latency_p99_us, 0); setVal("lat-max", st.latency_max_us, 0);
    setVal("replies", st.replies, 0); setVal("late", st.robot_late_packets, 0);
    setVal("gaps", st.ipoc_gaps, 0); setVal("missed", st.cycles_missed, 0);
    setVal("stale", st.stale_ipoc, 0); setVal("rejected", st.rejected, 0); setVal("clipped", st.clipped, 0);
    setVal("invalid-force", st.invalid_force_samples, 0); setVal("force-age", st.force_age_p99_us, 0);
    setVal("site-trials", st.site_trials, 0); setVal("site-late", st.site_late_steps, 0);
    setText($("sensor-status"), fmt(st.sensor_status_word));
    setText($("sensor-flags"), fmt(st.sensor_flags));
    setText($("sensor-errors"), [st.sensor_timeouts, st.sensor_errors, st.sensor_saturated].map((v) => fmt(v)).join(" / "));
    setText($("feed-lost"), fmt(st.feed_dropped) + " / " + fmt(S.feedLost || 0));
  }

  function renderTrials() {
    const body = $("trial-table").tBodies[0];
    body.textContent = "";
    for (const r of S.trials) {
      const tr = body.insertRow();
      tr.dataset.trial = String(r.trial);
      tr.dataset.eRmsRel = r.e_rms_rel === null || r.e_rms_rel === undefined ? "" : String(r.e_rms_rel);
      tr.dataset.npcEnergyJ = r.npc_energy_j === null || r.npc_energy_j === undefined ? "" : String(r.npc_energy_j);
      if (r.repeated) tr.className = "repeated";
      const cells = [r.trial, fmt(r.e_rms_rel, 4), r.e_max_m === null ? "-" : fmt(r.e_max_m * 1e3, 3),
                     fmt(r.npc_max_force_n, 3), fmt(r.npc_energy_j, 3),
                     r.learned === null || r.learned === undefined ? "-" : (r.learned ? "yes" : "no"),
                     (r.repeated ? "repeated: " : "") + (r.reason || "")];
      for (const v of cells) tr.insertCell().textContent = String(v);
    }
  }

  function renderEvents() {
    const ul = $("events");
    ul.textContent = "";
    for (const e of S.events.slice(-200).reverse()) {
      const li = document.createElement("li");
      li.className = e.kind;
      li.textContent = (e.t === null || e.t === undefined ? "" : Number(e.t).toFixed(3) + " s  ") + e.kind.toUpperCase() + "  " + e.text;
      ul.appendChild(li);
    }
  }

  function frame() {
    scheduled = false;
    if (dirty) { dirty = false; render(); }
  }

  // -- live --------------------------------------------------------------------------------------
  function live() {
    const es = new EventSource("/events");
    es.addEventListener("state", (m) => reset(JSON.parse(m.data)));
    es.addEventListener("rows", (m) => onRows(JSON.parse(m.data)));
    es.addEventListener("status", (m) => { S.status = JSON.parse(m.data); touch("status"); });
    es.addEventListener("trial", (m) => { S.trials.push(JSON.parse(m.data)); touch("trials"); });
    es.addEventListener("event", (m) => onEvent(JSON.parse(m.data)));
    es.addEventListener("meta", (m) => { S.meta = JSON.parse(m.data); setupAxes(); touch("rows"); });
    es.onerror = () => { if (!S.ended) $("mode").textContent = "reconnecting"; };
    let last = 0;
    setInterval(() => { $("rate").textContent = String(S.updates - last); last = S.updates; }, 1000);
  }

  // -- replay ------------------------------------------------------------------------------------
  // The snapshot's rows are the record's last WINDOW_S seconds, so the slider starts at the end;
  // each move asks for its window, and only the answer to the latest request is drawn (answers
  // can arrive out of order).
  let windowRequest = 0;
  function setupReplay(r) {
    $("replay").hidden = false;
    const sl = $("slider");
    sl.min = String(r.t_min); sl.max = String(r.t_max); sl.value = String(r.t_max);
    $("slider-t").textContent = Number(sl.value).toFixed(2);
    $("slider-t").dataset.loaded = String(r.t_max);
    let pending = null;
    sl.oninput = () => {
      $("slider-t").textContent = Number(sl.value).toFixed(2);
      clearTimeout(pending);
      pending = setTimeout(() => loadWindow(Number(sl.value)), 60);
    };
  }
  async function loadWindow(t) {
    const mine = ++windowRequest;
    const resp = await fetch("/api/window?t=" + encodeURIComponent(t) + "&span=" + WINDOW_S);
    if (!resp.ok || mine !== windowRequest) return;
    const doc = await resp.json();
    if (mine !== windowRequest) return;
    S.cols = emptyCols();
    appendRows(doc.cols);
    S.windowRows = doc.total;
    $("slider-t").dataset.loaded = String(t);
    touch("rows");
  }

  // -- actions -----------------------------------------------------------------------------------
  const CONFIRM = { stop: "Stop the robot now? RSI_MOVECORR ends with Stop; the run ends.",
                    abort: "Abort the current trial? It is not learned from and runs again.",
                    hold: "Hold before the next trial until released?", release: "Release the hold?" };
  async function act(action) {
    const out = $("action-result");
    if (S.mode === "replay") { out.dataset.accepted = "false"; out.textContent = "a replay has no robot"; return; }
    if (!window.confirm(CONFIRM[action])) { out.dataset.accepted = ""; out.textContent = action + ": cancelled"; return; }
    out.dataset.accepted = ""; out.textContent = action + ": sent";
    try {
      const resp = await fetch("/api/action", { method: "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ action: action, token: $("token").value.trim() }) });
      const doc = await resp.json();
      out.dataset.accepted = String(resp.ok && !!doc.accepted);
      out.dataset.status = String(resp.status);
      out.textContent = action + ": " + (resp.ok ? doc.what : "refused (" + resp.status + "): " + (doc.error || doc.what));
    } catch (err) {
      out.dataset.accepted = "false"; out.textContent = action + ": " + err;
    }
  }
  for (const b of document.querySelectorAll("#actions button")) b.addEventListener("click", () => act(b.dataset.action));
  if (location.hash.startsWith("#token=")) $("token").value = decodeURIComponent(location.hash.slice(7));

  window.addEventListener("resize", () => {
    for (const ch of Object.values(charts)) ch.setSize({ width: width(ch.root.parentElement), height: ch.height });
    for (const pair of Object.values(axisCharts)) {
      for (const ch of [pair.z, pair.f]) ch.setSize({ width: width(ch.root.parentElement), height: ch.height });
    }
  });
  window.rthshilMonitor = { S: S, charts: charts, axisCharts: () => axisCharts };
  S.cols = emptyCols();

  fetch("/api/state").then((r) => r.json()).then((doc) => {
    if (doc.mode === "replay") { reset(doc); } else { live(); }
  });
})();
