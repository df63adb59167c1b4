// suturecli replay viewer: the robot by forward kinematics of the logged joints (Pinocchio's chain,
// oMi[j] = oMi[parent] * M_j * R(axis_j, q_j)), the task's scene, the tip paths, a time slider and the
// error plots. Exposes window.sutureView = {duration_s, phases, seek(t_s), joints(), framePosition(name)}.
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("suture-data").textContent);
  function f64(b64) {
    const s = atob(b64), bytes = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
    return new Float64Array(bytes.buffer);
  }
  const T = f64(D.t), Q = D.q.map(f64), N = T.length, R = D.robot;

  // --- three.js scene (z up, metres, the robot base frame) ---
  const host = document.getElementById("scene");
  const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  host.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f5f7);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.001, 20);
  camera.up.set(0, 0, 1);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(1, -1, 2);
  scene.add(sun);
  const grid = new THREE.GridHelper(1.6, 16, 0xaaaaaa, 0xdddddd);
  grid.rotation.x = Math.PI / 2;
  scene.add(grid);

  function mat(rowMajor) { return new THREE.Matrix4().set(...rowMajor); }
  function material(rgba, opts) {
    return new THREE.MeshStandardMaterial(Object.assign({color: new THREE.Color(rgba[0], rgba[1], rgba[2]),
      transparent: rgba[3] < 1, opacity: rgba[3], roughness: 0.6, metalness: 0.1}, opts || {}));
  }
  // The robot's visual shapes (URDF primitives; cylinders along their z axis as in URDF).
  const shapes = R.shapes.map(function (s) {
    let g;
    if (s.type === "box") g = new THREE.BoxGeometry(s.size[0], s.size[1], s.size[2]);
    else if (s.type === "cylinder") { g = new THREE.CylinderGeometry(s.radius, s.radius, s.length, 32); g.rotateX(Math.PI / 2); }
    else g = new THREE.SphereGeometry(s.radius, 24, 16);
    const m = new THREE.Mesh(g, material(s.rgba));
    m.matrixAutoUpdate = false;
    scene.add(m);
    return {mesh: m, joint: s.joint, M: mat(s.M)};
  });
  const joints = R.joints.map(function (j) {
    return {parent: j.parent, M: mat(j.M), axis: new THREE.Vector3(j.axis[0], j.axis[1], j.axis[2]), iq: j.iq};
  });
  const frames = {};
  Object.keys(R.frames).forEach(function (k) { frames[k] = {joint: R.frames[k].joint, M: mat(R.frames[k].M)}; });

  function line(points, colour, width) {
    const g = new THREE.BufferGeometry().setFromPoints(points.map(function (p) { return new THREE.Vector3(p[0], p[1], p[2]); }));
    return new THREE.Line(g, new THREE.LineBasicMaterial({color: colour, linewidth: width || 1}));
  }
  function basisMatrix(a, b, n, c) {
    return new THREE.Matrix4().set(a[0], b[0], n[0], c[0], a[1], b[1], n[1], c[1], a[2], b[2], n[2], c[2], 0, 0, 0, 1);
  }
  function ball(p, r, colour) {
    const m = new THREE.Mesh(new THREE.SphereGeometry(r, 20, 12), new THREE.MeshStandardMaterial({color: colour}));
    m.position.set(p[0], p[1], p[2]);
    scene.add(m);
    return m;
  }
  const S = D.scene;
  // Body wall: a translucent disc in the wall plane through the trocar.
  const wall = new THREE.Mesh(new THREE.CircleGeometry(S.wall.radius, 64),
    new THREE.MeshStandardMaterial({color: 0xd04040, transparent: true, opacity: 0.12, side: THREE.DoubleSide, depthWrite: false}));
  wall.matrixAutoUpdate = false;
  wall.matrix.copy(basisMatrix(S.wall.a, S.wall.b, S.wall.normal, S.wall.centre));
  scene.add(wall);
  // Trocar: a ring in the wall plane and a point.
  const ring = new THREE.Mesh(new THREE.TorusGeometry(0.008, 0.0015, 8, 32), new THREE.MeshStandardMaterial({color: 0xb02020}));
  ring.matrixAutoUpdate = false;
  ring.matrix.copy(wall.matrix);
  scene.add(ring);
  ball(S.trocar, 0.002, 0xb02020);
  // Tissue: a square patch of the surface plane under the stitches.
  const tissue = new THREE.Mesh(new THREE.PlaneGeometry(2 * S.tissue.half, 2 * S.tissue.half),
    new THREE.MeshStandardMaterial({color: 0xe8a0a0, transparent: true, opacity: 0.55, side: THREE.DoubleSide, depthWrite: false}));
  tissue.matrixAutoUpdate = false;
  tissue.matrix.copy(basisMatrix(S.tissue.a, S.tissue.b, S.tissue.normal, S.tissue.centre));
  scene.add(tissue);
  const dot = Math.max(0.0004, 0.06 * S.needle_radius);
  S.entries.forEach(function (p) { ball(p, dot, 0x2ca02c); });
  S.exits.forEach(function (p) { ball(p, dot, 0x9467bd); });
  if (D.planned_tip.length) scene.add(line(D.planned_tip, 0xf28e2b));
  if (D.achieved_tip.length) scene.add(line(D.achieved_tip, 0x1f3b73));
  // The needle, held in the jaws: its points in the jaw_tip frame.
  const needle = new THREE.Group();
  needle.matrixAutoUpdate = false;
  const needleLine = line(S.needle_in_jaw, 0x333333);
  needle.add(needleLine);
  scene.add(needle);

  // --- forward kinematics and the pose shown ---
  const oMi = [new THREE.Matrix4()];
  const rot = new THREE.Matrix4();
  let shown = 0;
  function pose(k) {
    for (let j = 0; j < joints.length; j++) {
      const J = joints[j];
      rot.makeRotationAxis(J.axis, Q[J.iq][k]);
      oMi[j + 1] = (oMi[j + 1] || new THREE.Matrix4()).multiplyMatrices(oMi[J.parent], J.M).multiply(rot);
    }
    shapes.forEach(function (s) { s.mesh.matrix.multiplyMatrices(oMi[s.joint], s.M); });
    const F = frames.jaw_tip;
    needle.matrix.multiplyMatrices(oMi[F.joint], F.M);
    needle.matrixWorldNeedsUpdate = true;
    shown = k;
  }
  function rowAt(t) {  // the last row at or before t (sample and hold), clamped to the log
    let lo = 0, hi = N - 1;
    if (!(t > T[0])) return 0;
    if (t >= T[hi]) return hi;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (T[mid] <= t) lo = mid; else hi = mid; }
    return lo;
  }

  // --- camera: drag to orbit, wheel to zoom, shift-drag to pan ---
  const target = new THREE.Vector3(S.tissue.centre[0], S.tissue.centre[1], S.tissue.centre[2]);
  let radius = 1.9, az = -0.9, el = 0.4;
  target.multiplyScalar(0.6);  // between the base and the tissue: the whole arm in view
  function placeCamera() {
    camera.position.set(target.x + radius * Math.cos(el) * Math.cos(az), target.y + radius * Math.cos(el) * Math.sin(az),
      target.z + radius * Math.sin(el));
    camera.lookAt(target);
  }
  let drag = null;
  renderer.domElement.addEventListener("pointerdown", function (e) { drag = {x: e.clientX, y: e.clientY, pan: e.shiftKey}; });
  window.addEventListener("pointerup", function () { drag = null; });
  window.addEventListener("pointermove", function (e) {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const right = new THREE.Vector3().subVectors(camera.position, target).cross(camera.up).normalize();
      target.addScaledVector(right, dx * radius * 0.0015).addScaledVector(camera.up, dy * radius * 0.0015);
    } else { az -= dx * 0.008; el = Math.max(-1.5, Math.min(1.5, el + dy * 0.008)); }
    placeCamera();
  });
  renderer.domElement.addEventListener("wheel", function (e) {
    e.preventDefault();
    radius = Math.max(0.005, Math.min(5, radius * Math.exp(e.deltaY * 0.001)));
    placeCamera();
  }, {passive: false});
  function resize() {
    const w = host.clientWidth, h = host.clientHeight;
    renderer.setSize(w, h);
    camera.aspect = w / Math.max(1, h);
    camera.updateProjectionMatrix();
    drawPlots();
  }

  // --- plots under the scene, with a cursor at the time shown ---
  const plots = document.getElementById("plots");
  const names = Object.keys(D.traces);
  const colours = ["#1f77b4", "#d62728", "#2ca02c"];
  function drawPlots() {
    const dpr = window.devicePixelRatio || 1, w = plots.clientWidth, h = plots.clientHeight;
    plots.width = w * dpr; plots.height = h * dpr;
    const c = plots.getContext("2d");
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.clearRect(0, 0, w, h);
    const left = 60, right = 10, rowH = h / names.length, dur = Math.max(D.duration_s, 1e-9);
    const x = function (t) { return left + (w - left - right) * t / dur; };
    names.forEach(function (name, i) {
      const tr = D.traces[name], top = i * rowH + 12, bot = (i + 1) * rowH - 4;
      let ymax = 0;
      tr[1].forEach(function (v) { ymax = Math.max(ymax, Math.abs(v)); });
      ymax = ymax > 0 ? ymax : 1;
      c.fillStyle = "#333"; c.font = "11px sans-serif";
      c.fillText(name + "  (max " + ymax.toPrecision(3) + ")", left, top - 2);
      c.strokeStyle = "#ccc"; c.beginPath(); c.moveTo(left, bot); c.lineTo(w - right, bot); c.stroke();
      c.strokeStyle = colours[i % colours.length]; c.beginPath();
      tr[0].forEach(function (t, k) {
        const y = bot - (bot - top) * Math.abs(tr[1][k]) / ymax;
        if (k === 0) c.moveTo(x(t), y); else c.lineTo(x(t), y);
      });
      c.stroke();
    });
    c.strokeStyle = "#000"; c.beginPath(); c.moveTo(x(T[shown]), 0); c.lineTo(x(T[shown]), h); c.stroke();
  }

  // --- time: slider, play/pause, speed, phases ---
  const slider = document.getElementById("slider"), clock = document.getElementById("clock");
  const playBtn = document.getElementById("play"), speed = document.getElementById("speed");
  slider.max = String(D.duration_s);
  const phaseBar = document.getElementById("phases");
  const phaseColours = {dock: "#ddd", insert: "#b7e4b0", suture: "#c8c8c8", transfer: "#e6e6e6", retract: "#d8c4ec"};
  D.phases.forEach(function (p) {
    const d = document.createElement("div");
    d.style.left = (100 * p.t0_s / Math.max(D.duration_s, 1e-9)) + "%";
    d.style.width = (100 * (p.t1_s - p.t0_s) / Math.max(D.duration_s, 1e-9)) + "%";
    d.style.background = phaseColours[p.name] || "#eee";
    d.textContent = p.name;
    d.title = p.name + " " + p.t0_s.toFixed(2) + "-" + p.t1_s.toFixed(2) + " s";
    phaseBar.appendChild(d);
  });
  let now = 0, playing = false, last = null;
  function phaseAt(t) {
    for (let i = D.phases.length - 1; i >= 0; i--) if (t >= D.phases[i].t0_s) return D.phases[i].name;
    return D.phases.length ? D.phases[0].name : "";
  }
  function seek(t) {
    now = Math.max(0, Math.min(D.duration_s, Number(t) || 0));
    pose(rowAt(now));
    slider.value = String(now);
    clock.textContent = "t = " + now.toFixed(3) + " s / " + D.duration_s.toFixed(3) + " s, " + phaseAt(now) +
      " (" + D.kind + ")";
    drawPlots();
    renderer.render(scene, camera);
  }
  slider.addEventListener("input", function () { seek(parseFloat(slider.value)); });
  playBtn.addEventListener("click", function () {
    playing = !playing; last = null;
    if (playing && now >= D.duration_s) seek(0);
    playBtn.textContent = playing ? "pause" : "play";
  });
  function frame(ts) {
    if (playing) {
      if (last !== null) seek(now + (ts - last) / 1000 * parseFloat(speed.value));
      last = ts;
      if (now >= D.duration_s) { playing = false; playBtn.textContent = "play"; }
    }
    renderer.render(scene, camera);
    requestAnimationFrame(frame);
  }
  window.addEventListener("resize", resize);
  placeCamera();
  resize();
  seek(0);
  requestAnimationFrame(frame);

  window.sutureView = {
    duration_s: D.duration_s,
    phases: D.phases.map(function (p) { return {name: p.name, t0_s: p.t0_s, t1_s: p.t1_s}; }),
    seek: seek,
    joints: function () { return Q.map(function (col) { return col[shown]; }); },
    framePosition: function (name) {  // a URDF frame's origin now shown, base frame [m] (checks the page's FK)
      const F = frames[name], m = new THREE.Matrix4().multiplyMatrices(oMi[F.joint], F.M);
      return [m.elements[12], m.elements[13], m.elements[14]];
    },
  };
})();
