// tools/viewer/viewer.js: draws kinematch figures (3D stick skeletons on a
// 2D canvas with an orbit camera) with their kinetic-interval and Gaussian
// segment timelines, playing in sync along the matched (DTW) path.
//
// Data (window.KM_DATA, written by `kinematch view`):
//   { title, subtitle, bones: [[joint, parent]...], steps,
//     figures: [{ heading, lines: [..], frames: [[x,y,z,...]...],
//                 path: [frame per step], total, intervals: [[s,e]...],
//                 segments: [[s,e]...], window: [s,e], offset }] }
// frames[i] are joint positions (body sizes, y up) of timeline frame
// offset + i; path[t] is the timeline frame shown at step t.
// Live mode (window.KM_LIVE): figures come from Server-Sent Events on
// /events (see tools/viewer/live_view.cc).
// URL hash: #frame=N shows step N, paused; &yaw=D&pitch=D&zoom=Z.
(function () {
  'use strict';
  var data = window.KM_DATA || { figures: [], bones: [], steps: 1 };
  var cam = { yaw: 0.6, pitch: 0.25, zoom: 1.0 };
  var state = { step: 0, playing: true, last: 0, fps: 30 };
  var views = [];

  function $(id) { return document.getElementById(id); }

  function parseHash() {
    var h = {};
    (location.hash || '').replace(/^#/, '').split('&').forEach(function (kv) {
      var p = kv.split('=');
      if (p.length === 2) h[p[0]] = parseFloat(p[1]);
    });
    return h;
  }

  function project(p, w, h, scale) {
    var cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw);
    var cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
    var x = cy * p[0] + sy * p[2];
    var z = -sy * p[0] + cy * p[2];
    var y = p[1] - 0.6;
    var y2 = cp * y - sp * z;
    var z2 = sp * y + cp * z;
    var f = 3.2 / (3.2 + z2);
    return [w / 2 + x * scale * f, h * 0.5 - y2 * scale * f, z2];
  }

  function jointColor(j) {
    // Left joints blue, right red, spine grey (canonical body order).
    if ((j >= 5 && j <= 7) || (j >= 11 && j <= 14)) return '#1f77b4';
    if ((j >= 8 && j <= 10) || (j >= 15 && j <= 18)) return '#d62728';
    return '#555';
  }

  function drawSkeleton(v, frame) {
    var c = v.skel, g = c.getContext('2d');
    g.clearRect(0, 0, c.width, c.height);
    var scale = c.height * 0.62 * cam.zoom;
    // Ground grid.
    g.strokeStyle = '#d8dce3';
    g.lineWidth = 1;
    for (var k = -2; k <= 2; ++k) {
      var a = project([k * 0.25, 0, -0.5], c.width, c.height, scale);
      var b = project([k * 0.25, 0, 0.5], c.width, c.height, scale);
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
      a = project([-0.5, 0, k * 0.25], c.width, c.height, scale);
      b = project([0.5, 0, k * 0.25], c.width, c.height, scale);
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    }
    if (!frame) return;
    var pts = [];
    for (var j = 0; 3 * j + 2 < frame.length; ++j) {
      var p = [frame[3 * j], frame[3 * j + 1], frame[3 * j + 2]];
      pts.push(p[0] !== null && isFinite(p[0]) ? project(p, c.width, c.height, scale) : null);
    }
    g.lineCap = 'round';
    g.lineWidth = 4;
    var parent = {};
    data.bones.forEach(function (bn) { parent[bn[0]] = bn[1]; });
    data.bones.forEach(function (bn) {
      // A joint the data lacks (features of a partial joint set) is skipped:
      // the bone goes to the nearest ancestor that is there.
      var a = pts[bn[0]], p = bn[1];
      while (p !== undefined && !pts[p]) p = parent[p];
      var b = p === undefined ? null : pts[p];
      if (!a || !b) return;
      g.strokeStyle = jointColor(bn[0]);
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    });
    g.fillStyle = '#222';
    pts.forEach(function (p) {
      if (!p) return;
      g.beginPath(); g.arc(p[0], p[1], 3, 0, 2 * Math.PI); g.fill();
    });
  }

  function drawTimeline(v, tf) {
    var fig = v.fig, c = v.timeline, g = c.getContext('2d');
    var w = c.width, n = Math.max(1, fig.total);
    g.clearRect(0, 0, w, c.height);
    function X(f) { return f / n * w; }
    g.fillStyle = '#eee';
    g.fillRect(0, 0, w, c.height);
    (fig.intervals || []).forEach(function (r, i) {
      g.fillStyle = i % 2 ? '#98df8a' : '#2ca02c';
      g.fillRect(X(r[0]), 2, Math.max(1, X(r[1]) - X(r[0])), 12);
    });
    (fig.segments || []).forEach(function (r, i) {
      g.fillStyle = i % 2 ? '#aec7e8' : '#1f77b4';
      g.fillRect(X(r[0]), 17, Math.max(1, X(r[1]) - X(r[0])), 12);
    });
    if (fig.window) {
      g.strokeStyle = '#d62728';
      g.lineWidth = 2;
      g.strokeRect(X(fig.window[0]) + 1, 1, Math.max(2, X(fig.window[1]) - X(fig.window[0]) - 2), 30);
    }
    if (tf !== null && tf !== undefined) {
      g.fillStyle = '#000';
      g.fillRect(X(tf) - 1, 0, 2, c.height);
    }
  }

  function frameAt(fig, step) {
    if (!fig.frames || fig.frames.length === 0) return { tf: null, frame: null };
    var tf = fig.path ? fig.path[Math.min(step, fig.path.length - 1)] : step;
    var i = Math.max(0, Math.min(fig.frames.length - 1, tf - (fig.offset || 0)));
    return { tf: tf, frame: fig.frames[i] };
  }

  function render() {
    views.forEach(function (v) {
      var f = frameAt(v.fig, state.step);
      drawSkeleton(v, f.frame);
      drawTimeline(v, f.tf);
    });
    $('readout').textContent = 'frame ' + state.step + ' / ' + Math.max(0, data.steps - 1);
    $('slider').value = state.step;
    document.body.setAttribute('data-step', String(state.step));
    // Where the skeletons are drawn (page pixels), for screenshot checks.
    document.body.setAttribute('data-skel-rects', views.map(function (v) {
      var r = v.skel.getBoundingClientRect();
      return [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height]
        .map(Math.round).join(',');
    }).join(';'));
  }

  function buildFigures() {
    var root = $('figures');
    root.innerHTML = '';
    views = [];
    data.figures.forEach(function (fig, i) {
      var div = document.createElement('div');
      div.className = 'figure' + (i === 0 && !window.KM_LIVE ? ' query' : '') +
        (fig.alert ? ' alert' : '');
      var h = document.createElement('h2');
      h.textContent = fig.heading;
      var meta = document.createElement('div');
      meta.className = 'meta';
      meta.textContent = (fig.lines || []).join(' \u00b7 ');
      var skel = document.createElement('canvas');
      skel.className = 'skel';
      skel.width = 240; skel.height = 260;
      var tl = document.createElement('canvas');
      tl.className = 'timeline';
      tl.width = 240; tl.height = 32;
      div.appendChild(h); div.appendChild(meta); div.appendChild(skel); div.appendChild(tl);
      root.appendChild(div);
      var v = { fig: fig, skel: skel, timeline: tl };
      attachOrbit(skel);
      tl.addEventListener('click', function (e) {
        // Jump to the step whose frame is nearest the click.
        var f = (e.offsetX / tl.width) * fig.total, best = 0, bd = 1e9;
        for (var t = 0; fig.path && t < fig.path.length; ++t) {
          var d = Math.abs(fig.path[t] - f);
          if (d < bd) { bd = d; best = t; }
        }
        setStep(best); setPlaying(false);
      });
      views.push(v);
    });
  }

  // Orbit (drag) and zoom (wheel), shared by every figure.
  var drag = null;
  function attachOrbit(c) {
    c.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY]; });
    c.addEventListener('wheel', function (e) {
      e.preventDefault();
      cam.zoom = Math.max(0.2, Math.min(5, cam.zoom * (e.deltaY > 0 ? 0.9 : 1.1)));
      render();
    }, { passive: false });
  }
  window.addEventListener('mouseup', function () { drag = null; });
  window.addEventListener('mousemove', function (e) {
    if (!drag) return;
    cam.yaw += (e.clientX - drag[0]) * 0.01;
    cam.pitch = Math.max(-1.4, Math.min(1.4, cam.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    render();
  });

  function setStep(s) {
    state.step = Math.max(0, Math.min(data.steps - 1, s | 0));
    render();
  }
  function setPlaying(p) {
    state.playing = p;
    $('play').textContent = p ? 'pause' : 'play';
  }

  function tick(ts) {
    if (state.playing && data.steps > 1 && ts - state.last >= 1000 / state.fps) {
      state.last = ts;
      setStep((state.step + 1) % data.steps);
    }
    window.requestAnimationFrame(tick);
  }

  function applyHash() {
    var h = parseHash();
    if (isFinite(h.yaw)) cam.yaw = h.yaw;
    if (isFinite(h.pitch)) cam.pitch = h.pitch;
    if (isFinite(h.zoom)) cam.zoom = h.zoom;
    if (isFinite(h.frame)) { setPlaying(false); setStep(h.frame); } else { render(); }
  }

  function setData(d) {
    data = d;
    $('title').textContent = d.title || 'kinematch';
    $('subtitle').textContent = d.subtitle || '';
    $('slider').max = Math.max(0, (d.steps || 1) - 1);
    if (state.step >= d.steps) state.step = 0;
    buildFigures();
    render();
  }
  window.KM_SET_DATA = setData;

  function init() {
    state.fps = data.fps || 30;
    $('slider').addEventListener('input', function () {
      setPlaying(false);
      setStep(parseInt($('slider').value, 10));
    });
    $('play').addEventListener('click', function () { setPlaying(!state.playing); });
    window.addEventListener('hashchange', applyHash);
    setData(data);
    applyHash();
    if (window.KM_LIVE) startLive();
    window.requestAnimationFrame(tick);
    document.body.setAttribute('data-ready', '1');
  }

  // Live mode: each event is the whole page state (sessions x figures).
  function startLive() {
    var es = new EventSource('/events');
    es.addEventListener('state', function (e) {
      var d = JSON.parse(e.data);
      d.bones = d.bones || data.bones;
      setData(d);
      $('status').textContent = (d.log || []).join('\n');
      document.body.setAttribute('data-updates',
        String(1 + parseInt(document.body.getAttribute('data-updates') || '0', 10)));
    });
  }

  init();
})();
