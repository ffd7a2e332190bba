// The report's interactive cloud and surface: reads the JSON beside it (see cloud_viewer.py) and draws
// it with three.js (the global DMVSNetThree). Sets data-state on its element to "ready", "no-webgl" or
// "error" so a reader (or a test) can tell whether it was drawn, and data-show to what is shown
// ("mesh" or "points").
(function () {
  "use strict";
  var T = window.DMVSNetThree;

  function bytes(b64) {
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }

  function cloudGeometry(data) {
    var q = new Uint16Array(bytes(data.points).buffer);
    var pos = new Float32Array(q.length);
    // Positions relative to the cloud's centre keep float32 precise for SfM coordinates far from 0.
    for (var i = 0; i < q.length; i++) pos[i] = data.origin[i % 3] + q[i] * data.step[i % 3] - data.centre[i % 3];
    var g = new T.BufferGeometry();
    g.setAttribute("position", new T.BufferAttribute(pos, 3));
    g.setAttribute("color", new T.BufferAttribute(bytes(data.colors), 3, true));
    return g;
  }

  // The mesh's colours are sRGB bytes; three.js takes vertex colours as linear and encodes its output
  // as sRGB, so they are decoded here (else every colour would come out paler than in the photos).
  function linearColors(rgb) {
    var out = new Float32Array(rgb.length);
    for (var i = 0; i < rgb.length; i++) {
      var c = rgb[i] / 255;
      out[i] = c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
    }
    return out;
  }

  function meshGeometry(data) {
    var m = data.mesh, q = new Uint16Array(bytes(m.vertices).buffer);
    var pos = new Float32Array(q.length);
    for (var i = 0; i < q.length; i++) pos[i] = m.origin[i % 3] + q[i] * m.step[i % 3] - data.centre[i % 3];
    var faces = bytes(m.faces);
    var g = new T.BufferGeometry();
    g.setAttribute("position", new T.BufferAttribute(pos, 3));
    g.setAttribute("color", new T.BufferAttribute(linearColors(bytes(m.colors)), 3));
    g.setIndex(new T.BufferAttribute(m.index_bits === 16 ? new Uint16Array(faces.buffer) :
      new Uint32Array(faces.buffer), 1));
    g.computeVertexNormals();
    return g;
  }

  function frustumLines(data) {
    var f = data.frusta ? new Float32Array(bytes(data.frusta).buffer) : new Float32Array(0);
    for (var i = 0; i < f.length; i++) f[i] -= data.centre[i % 3];
    var per = 16 * 3, out = [];
    for (var c = 0; c * per < f.length; c++) {
      var g = new T.BufferGeometry();
      g.setAttribute("position", new T.BufferAttribute(f.slice(c * per, (c + 1) * per), 3));
      out.push(new T.LineSegments(g, new T.LineBasicMaterial({ color: 0xd62728 })));
    }
    return out;
  }

  function local(data, p) {
    return new T.Vector3(p[0] - data.centre[0], p[1] - data.centre[1], p[2] - data.centre[2]);
  }

  function start(root) {
    var data = JSON.parse(root.querySelector(".viewer-data").textContent);
    var canvas = root.querySelector("canvas");
    var status = root.querySelector(".viewer-status");
    var renderer;
    try {
      renderer = new T.WebGLRenderer({ canvas: canvas, antialias: true, preserveDrawingBuffer: true });
    } catch (e) {
      root.dataset.state = "no-webgl";
      status.textContent = "This browser cannot draw the interactive cloud (no WebGL); the pictures " +
        "above show it.";
      return;
    }
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setClearColor(0xfafafa, 1);
    var scene = new T.Scene();
    var material = new T.PointsMaterial({ size: 2, vertexColors: true, sizeAttenuation: false });
    var points = new T.Points(cloudGeometry(data), material);
    scene.add(points);
    var surface = null, light = null;
    if (data.mesh) {
      // Lambert shading under an ambient share and a light that moves with the camera, from above
      // and to the left of it (so the side looked at is lit, and its relief shows); both sides drawn,
      // as a trimmed surface is seen from behind too. (three.js's lights carry a factor of pi: a
      // surface facing the camera gets about its full colour.)
      surface = new T.Mesh(meshGeometry(data), new T.MeshLambertMaterial({ vertexColors: true,
        side: T.DoubleSide }));
      scene.add(surface);
      scene.add(new T.AmbientLight(0xffffff, 0.35 * Math.PI));
      light = new T.DirectionalLight(0xffffff, 0.8 * Math.PI);
    }
    var frusta = frustumLines(data), showFrusta = true, current = -1;
    frusta.forEach(function (l) { scene.add(l); });

    // Looking through an input camera, every frustum is hidden: the neighbours' pyramids would frame
    // the picture (in a forward-facing set they all point the same way). They return on the first drag.
    function updateFrusta() {
      frusta.forEach(function (l) { l.visible = showFrusta && current < 0; });
    }

    var first = data.cameras.length ? data.cameras[0] : null;
    var camera = new T.PerspectiveCamera(first ? first.fov : 50, 1, data.near, data.far);
    // OrbitControls turns about camera.up, so it must be set before the controls are made.
    camera.up.set(data.up[0], data.up[1], data.up[2]);
    var controls = new T.OrbitControls(camera, canvas);
    if (light) {  // (in the camera's frame: the light and its target move with it)
      light.position.set(-0.5, 0.7, 0);
      light.target.position.set(0, 0, -1);
      camera.add(light);
      camera.add(light.target);
      scene.add(camera);
    }
    var aspect = first ? first.aspect : 4 / 3;

    function render() { renderer.render(scene, camera); }

    function showWhat(what) {
      var mesh = what === "mesh" && surface !== null;
      if (surface) surface.visible = mesh;
      points.visible = !mesh;
      root.dataset.show = mesh ? "mesh" : "points";
      render();
    }

    function resize() {
      var w = Math.max(canvas.parentElement.clientWidth, 100);
      var h = Math.round(Math.min(w / aspect, window.innerHeight * 0.8));
      renderer.setSize(w, h, false);
      canvas.style.height = h + "px";
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      render();
    }

    function show(c, index) {
      current = index;
      updateFrusta();
      camera.position.copy(local(data, c.centre));
      controls.target.copy(local(data, c.target));
      camera.fov = c.fov;
      controls.update();
      camera.updateProjectionMatrix();
      render();
    }

    controls.addEventListener("change", render);
    controls.addEventListener("start", function () { current = -1; updateFrusta(); });
    root.querySelectorAll("button[data-camera]").forEach(function (b) {
      b.addEventListener("click", function () { show(data.cameras[+b.dataset.camera], +b.dataset.camera); });
    });
    root.querySelector(".viewer-size").addEventListener("input", function (e) {
      material.size = +e.target.value;
      render();
    });
    root.querySelector(".viewer-frusta").addEventListener("change", function (e) {
      showFrusta = e.target.checked;
      updateFrusta();
      render();
    });
    var choice = root.querySelector(".viewer-show");
    if (choice) choice.addEventListener("change", function (e) { showWhat(e.target.value); });
    window.addEventListener("resize", resize);
    show(first || data.home, first ? 0 : -1);
    showWhat(choice ? choice.value : "points");
    resize();
    root.dataset.state = "ready";
    var shown = data.count.toLocaleString("en") + " of " + data.total.toLocaleString("en") + " points";
    if (data.mesh) {
      shown += ", " + data.mesh.count.toLocaleString("en") + " of " + data.mesh.total.toLocaleString("en") +
        " faces of the surface";
    }
    status.textContent = shown + " shown. Drag to turn, right-drag to move, scroll to zoom; the buttons jump " +
      "to an input camera.";
  }

  document.querySelectorAll(".dmvsnet-viewer").forEach(function (root) {
    try {
      start(root);
    } catch (e) {
      root.dataset.state = "error";
      console.error("dmvsnet viewer:", e);
    }
  });
})();
