// gaze_monitor's web view: polls /api/state (only the cycles after the last
// one it has) and redraws the charts and tables. uPlot is served by
// gaze_monitor itself (vendored from npm at build time).
'use strict';

const POLL_MS = 500;           // live
const POLL_RECORDING_MS = 5000; // a finished recording does not change
const COLOURS = ['#2358c4', '#c2410c', '#107a2e', '#7c3aed', '#b91c1c', '#0e7490', '#a16207', '#be185d'];

let info = null;
let lastSeq = 0;
let updates = 0;
const data = { t: [], error: [], error0: [], pan: [], tilt: [], tpan: [], ttilt: [], q: [], lat: [[], [], [], [], []], status: [] };
const charts = {};

function $(id) { return document.getElementById(id); }
function text(id, v) { $(id).textContent = v; }
function fmt(v, d) { return v === null || v === undefined || !isFinite(v) ? '-' : Number(v).toFixed(d); }
function clock(s) { return new Date(s * 1000).toISOString().substring(11, 23); }
function esc(s) { return String(s).replace(/[&<>"]/g, c => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c])); }

function width(id) { return Math.max(320, $(id).parentElement.clientWidth - 24); }

function makeChart(id, labels, height) {
  const series = [{}].concat(labels.map((l, i) => ({ label: l, stroke: COLOURS[i % COLOURS.length], width: 1.5, spanGaps: false })));
  const opts = { width: width(id), height: height || 220, series, scales: { x: { time: true } },
                 axes: [{}, { size: 50 }], legend: { live: true }, cursor: { drag: { x: true, y: false } } };
  const empty = [[]].concat(labels.map(() => []));
  charts[id] = new uPlot(opts, empty, $(id));
}

function setup() {
  text('mode', info.mode === 'live' ? 'live' : 'finished recording');
  makeChart('chart-error', ['pointing error (goal in force)', 'target 0']);
  makeChart('chart-pantilt', ['camera pan θ', 'camera tilt θ', 'target pan θf', 'target tilt θf']);
  makeChart('chart-joints', info.joints.map(j => j.name), 200);
  makeChart('chart-latency', info.latency_stages);
  data.q = info.joints.map(() => []);
  // One bar per joint: its range [min, max], a mark at the current position.
  const bars = $('joint-bars');
  info.joints.forEach((j, i) => {
    const row = document.createElement('div');
    row.className = 'joint';
    const zero = 100 * (0 - j.min_deg) / (j.max_deg - j.min_deg);
    row.innerHTML = `<span>${esc(j.name)}</span><div class="bar" id="bar-${i}"><div class="zero" style="left:${zero}%"></div>` +
                    `<div class="mark"></div></div><span class="muted" id="bar-text-${i}">-</span>`;
    bars.appendChild(row);
  });
  window.addEventListener('resize', () => {
    for (const id in charts) charts[id].setSize({ width: width(id), height: charts[id].height });
  });
}

function append(c) {
  const n = c.t.length;
  for (let k = 0; k < n; ++k) {
    data.t.push(c.t[k]);
    data.error.push(c.error_deg[k]);
    data.error0.push(c.target0_error_deg ? c.target0_error_deg[k] : null);
    data.pan.push(c.pan_deg[k]);
    data.tilt.push(c.tilt_deg[k]);
    data.tpan.push(c.target_pan_deg[k]);
    data.ttilt.push(c.target_tilt_deg[k]);
    data.status.push(c.status[k]);
    data.q.forEach((a, i) => a.push(c.q_deg[i] ? c.q_deg[i][k] : null));
    data.lat.forEach((a, s) => a.push(c.latency_ms[s][k]));
  }
  // A cycle whose servo apply never came is finished up to 200 ms after later
  // ones (docs/RECORDING.md, how cycles are joined): the stream is in the
  // order cycles were finished, the charts want time order.
  let sorted = true;
  for (let k = Math.max(1, data.t.length - n); k < data.t.length && sorted; ++k) sorted = data.t[k - 1] <= data.t[k];
  if (!sorted) {
    const order = data.t.map((_, k) => k).sort((a, b) => data.t[a] - data.t[b]);
    const permute = a => order.map(k => a[k]);
    for (const key of ['t', 'error', 'error0', 'pan', 'tilt', 'tpan', 'ttilt', 'status']) data[key] = permute(data[key]);
    data.q = data.q.map(permute);
    data.lat = data.lat.map(permute);
  }
  // The window: the ring's size, as the server keeps it.
  const extra = data.t.length - info.capacity;
  if (extra > 0) {
    for (const key of ['t', 'error', 'error0', 'pan', 'tilt', 'tpan', 'ttilt', 'status']) data[key].splice(0, extra);
    data.q.forEach(a => a.splice(0, extra));
    data.lat.forEach(a => a.splice(0, extra));
  }
}

function median(a) {
  const v = a.filter(x => x !== null && isFinite(x)).sort((x, y) => x - y);
  return v.length ? v[Math.floor(v.length / 2)] : null;
}

function drawJoints() {
  const last = data.t.length - 1;
  info.joints.forEach((j, i) => {
    const q = last >= 0 ? data.q[i][last] : null;
    const bar = $('bar-' + i);
    if (q === null || q === undefined) { text('bar-text-' + i, '-'); return; }
    const f = (q - j.min_deg) / (j.max_deg - j.min_deg);
    bar.querySelector('.mark').style.left = `calc(${Math.min(1, Math.max(0, f)) * 100}% - 1px)`;
    bar.classList.toggle('near', f < 0.05 || f > 0.95);
    text('bar-text-' + i, `${fmt(q, 1)}° in [${fmt(j.min_deg, 0)}, ${fmt(j.max_deg, 0)}]`);
  });
}

function drawLatencyTable() {
  const rows = info.latency_stages.map((s, k) => `<tr><td>${esc(s)}</td><td>${fmt(median(data.lat[k]), 3)} ms</td></tr>`);
  $('latency-table').innerHTML = '<tr><th>stage</th><th>median over the window</th></tr>' + rows.join('');
}

function drawHealth(services) {
  const rows = [];
  for (const s of services) {
    const topics = s.topics.length ? s.topics : [null];
    topics.forEach((t, i) => {
      const head = i === 0
        ? `<td>${esc(s.service)}</td><td>${s.instance}</td><td class="${s.health}" data-health="${s.health}">${s.health}</td>` +
          `<td>${fmt(s.last_seen_age_s, 1)} s ${info.mode === 'live' ? 'ago' : 'before the end'}</td><td>${esc(s.state)}</td>`
        : '<td></td><td></td><td></td><td></td><td></td>';
      const nz = v => `<td class="${v ? 'nz' : ''}">${v}</td>`;
      const cells = t ? `<td>${esc(t.topic)}</td>${nz(t.deadline_missed)}${nz(t.liveliness_lost)}${nz(t.sample_lost)}` +
                        `${nz(t.incompatible_qos)}${nz(t.rejected)}<td>${t.alive_writers}</td><td>${t.samples}</td>`
                      : '<td colspan="8"></td>';
      rows.push(`<tr data-service="${esc(s.service)}" data-instance="${s.instance}">${head}${cells}</tr>`);
    });
  }
  $('health').querySelector('tbody').innerHTML = rows.join('');
}

function drawEvents(events) {
  $('events').querySelector('tbody').innerHTML = events.map(e =>
    `<tr><td>${clock(e.time_ns * 1e-9)}</td><td>${esc(e.service)}</td><td>${e.instance}</td><td>${esc(e.topic)}</td>` +
    `<td>${esc(e.counter)}</td><td>${e.old === null ? '(first seen)' : e.old}</td><td>${e.new}</td></tr>`).join('');
}

// The controllers' gaze events (gaze/gaze_event): what became of each goal.
function drawGazeEvents(events) {
  $('gaze-events').querySelector('tbody').innerHTML = (events || []).map(e =>
    `<tr data-type="${esc(e.type)}" data-goal="${e.goal_seq}"><td>${clock(e.time_ns * 1e-9)}</td><td>${esc(e.type)}</td>` +
    `<td>${e.client_id === 0 ? 'default' : e.goal_seq}</td><td>${e.client_id}</td><td>${esc(e.mode)}</td>` +
    `<td>${fmt(e.error_deg, 2)}°</td><td>${e.controller_id}</td><td>${esc(e.text)}</td></tr>`).join('');
}

// The goal in force: identity, mode, state, and the error against it.
function drawGoal(g) {
  text('goal-id', !g ? '-' : g.client_id === 0 ? 'default (track target 0)' : `${g.goal_seq} of client ${g.client_id}`);
  text('goal-mode', g ? g.mode : '-');
  text('goal-state', g ? g.state : '-');
  const t0 = g ? fmt(g.target0_error_deg, 2) : '-';
  text('target0-error-now', t0 === '-' ? '-' : t0 + '°');
}

function draw(state) {
  charts['chart-error'].setData([data.t, data.error, data.error0]);
  charts['chart-pantilt'].setData([data.t, data.pan, data.tilt, data.tpan, data.ttilt]);
  charts['chart-joints'].setData([data.t].concat(data.q));
  charts['chart-latency'].setData([data.t].concat(data.lat));
  drawJoints();
  drawLatencyTable();
  drawHealth(state.services);
  drawEvents(state.qos_events);
  drawGazeEvents(state.gaze_events);
  drawGoal(state.goal);
  const last = data.t.length - 1;
  text('cycles-total', state.cycles_total);
  text('latest-time', last >= 0 ? clock(data.t[last]) : '-');
  text('ctl-status', last >= 0 ? (info.status_names[data.status[last]] || 'UNKNOWN') : '-');
  const err = last >= 0 ? fmt(data.error[last], 2) : '-';
  // No error under RELAX (nothing to judge), nor for a tracked target without truth.
  text('error-now', err === '-' ? (state.goal && state.goal.mode === 'RELAX' ? 'n/a (relaxed)' : '-') : err + '°');
  text('deadline-missed', state.deadline_missed === 0 ? 'none' : state.deadline_missed);
  text('liveliness-lost', state.liveliness_lost === 0 ? 'none' : state.liveliness_lost);
  document.body.dataset.lastSeq = state.last_seq;
  document.body.dataset.updates = ++updates;
}

async function poll() {
  try {
    if (!info) {
      info = await (await fetch('api/info', { cache: 'no-store' })).json();
      setup();
    }
    const state = await (await fetch('api/state?since=' + lastSeq, { cache: 'no-store' })).json();
    append(state.cycles);
    lastSeq = state.last_seq;
    draw(state);
    text('conn', info.mode === 'live' ? 'live' : 'recording');
    $('conn').className = '';
  } catch (e) {
    // The monitor stopped or restarted: say so on the page, try again.
    text('conn', 'no connection to gaze_monitor');
    $('conn').className = 'bad';
  }
  setTimeout(poll, info && info.mode !== 'live' ? POLL_RECORDING_MS : POLL_MS);
}

poll();
