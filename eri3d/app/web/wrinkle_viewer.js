// Wrinkle-map slider viewer: a GLB from eri3d.texture.wrinkle_export, its morph targets
// and its ERI wrinkle maps driven live by the same sliders. Per fragment:
//   albedo' = albedo * exp(sum_i s_i * logR_i),  logR decoded as extras.eri3d_wrinkle_maps says.
// Draws on demand (a slider, the camera, a resize). document.body.dataset.state is
// 'loading' | 'ready' | 'error' (window.wmFail, a classic script of the page, shows errors).
// For tests: window.wmReady (the last change is on screen), window.wmReadyMs (ms from
// navigation start to the first picture), window.wmSet(name, weight), window.wmMesh (the
// loaded THREE.Mesh: its decoded morph attributes).
// With cfg.track (eri3d animate --preview) it plays a blendshape track, every name's
// weight set per frame at cfg.track.fps, looping: window.wmFrame is the frame shown,
// window.wmPlay(bool) starts and stops it, window.wmShowFrame(i) shows one frame (stopped).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { inflate, makeRenderer } from 'eri3d/viewer';

async function main() {
  const cfg = JSON.parse(document.getElementById('wm-data').textContent);
  const host = document.getElementById('wm-canvas');
  let renderer;
  try {
    renderer = makeRenderer({ preserveDrawingBuffer: true });
  } catch (e) {
    throw new Error('WebGL could not be started in this browser (' + e.message + ')');
  }
  const gltf = await new GLTFLoader().parseAsync(await inflate(cfg.glb, cfg.encoding), '');
  const desc = (gltf.parser.json.extras || {}).eri3d_wrinkle_maps;
  if (!desc) throw new Error('the model carries no wrinkle maps (extras.eri3d_wrinkle_maps)');
  const meshes = [];
  gltf.scene.traverse((o) => { if (o.isMesh) meshes.push(o); });
  if (!meshes.length) throw new Error('the model holds no mesh');
  const mesh = meshes[0];
  window.wmMesh = mesh;
  window.wmMeshes = meshes;
  // a rig's GLB (eri3d.meshes.rig_export) has one primitive per UDIM tile, each with its own
  // maps (desc.tiles, matched by material name); the built-in GLB has one set (desc.maps)
  const tileOf = {};
  for (const t of desc.tiles || []) tileOf[t.material] = t;
  const unlit = desc.use === 'appearance';
  const nSlots = Math.ceil(desc.maps.length / 3) * 3;
  const exps = new Float32Array(nSlots);
  const slotOf = {};
  desc.maps.forEach((m, i) => {
    (slotOf[m.blendshape] = slotOf[m.blendshape] || []).push({ slot: i, gain: m.gain });
  });
  const shared = { wmS: { value: exps }, wmOn: { value: 1.0 } };
  async function wrinkleMaterial(o) {
    const maps = (tileOf[o.material.name] || {}).maps || desc.maps;
    const texIdx = [...new Set(maps.map((m) => m.gltf_texture))].sort((a, b) => a - b);
    const wrinkleTex = await Promise.all(texIdx.map((i) => gltf.parser.getDependency('texture', i)));
    for (const t of wrinkleTex) { t.colorSpace = THREE.NoColorSpace; t.needsUpdate = true; }
    const Material = unlit ? THREE.MeshBasicMaterial : THREE.MeshLambertMaterial;
    const mat = new Material({ map: o.material.map, name: o.material.name });
    const uniforms = Object.assign({}, shared);
    wrinkleTex.forEach((t, k) => { uniforms['wm' + k] = { value: t }; });
    mat.onBeforeCompile = (shader) => {
      Object.assign(shader.uniforms, uniforms);
      let decl = `uniform float wmS[${nSlots}];\nuniform float wmOn;\n`;
      let body = 'float wmLog = 0.0; vec3 wmT;\n';
      maps.forEach((m, i) => {   // map i of this tile: texture texIdx.indexOf(...), its channel
        if (i % 3) return;
        const k = texIdx.indexOf(m.gltf_texture);
        decl += `uniform sampler2D wm${k};\n`;
        body += `wmT = (texture2D(wm${k}, vMapUv).rgb * 255.0 - 128.0) / 127.0;\n`
          + `wmT = sign(wmT) * wmT * wmT * ${desc.decode.log_range.toFixed(6)};\n`
          + `wmLog += dot(wmT, vec3(wmS[${i}], wmS[${i + 1}], wmS[${i + 2}]));\n`;
      });
      shader.fragmentShader = decl + shader.fragmentShader.replace(
        '#include <map_fragment>', `#include <map_fragment>\n${body}diffuseColor.rgb *= mix(1.0, exp(wmLog), wmOn);\n`);
    };
    // three.js defines vMapUv only with a map: a white 1x1 stands in for a rig without colour
    if (!mat.map) {
      mat.map = new THREE.DataTexture(new Uint8Array([255, 255, 255, 255]), 1, 1);
      mat.map.needsUpdate = true;
      mat.map.wrapS = mat.map.wrapT = THREE.RepeatWrapping;
    }
    o.material = mat;
  }
  await Promise.all(meshes.map(wrinkleMaterial));
  const uniforms = shared;

  const names = mesh.geometry.userData.targetNames || gltf.parser.json.meshes[0].extras.targetNames;
  const dict = {};
  names.forEach((n, i) => { dict[n] = i; });
  for (const o of meshes) o.morphTargetDictionary = dict;
  const weights = {};

  function update() {
    exps.fill(0);
    for (const [b, w] of Object.entries(weights)) {
      if (dict[b] !== undefined) for (const o of meshes) o.morphTargetInfluences[dict[b]] = w;
      for (const { slot, gain } of slotOf[b] || []) {
        exps[slot] = desc.mode === 'saturating' ? Math.min(1, gain * w) : w;
      }
    }
  }

  renderer.setPixelRatio(1);
  host.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color('#6b6b6b');
  scene.add(gltf.scene);
  for (const l of desc.baking_rig.lights) {
    const d = new THREE.DirectionalLight(0xffffff, l.intensity * Math.PI);
    d.position.set(-l.direction[0], -l.direction[1], -l.direction[2]);
    scene.add(d);
  }
  scene.add(new THREE.AmbientLight(0xffffff, desc.baking_rig.ambient[0] * Math.PI));
  const camera = new THREE.PerspectiveCamera(20, 1, 0.05, 10);
  const controls = new OrbitControls(camera, renderer.domElement);

  // front view (+z towards the viewer), the head's bounding box filling ~92 % of the view
  function frame() {
    const box = new THREE.Box3().setFromObject(gltf.scene);
    const size = box.getSize(new THREE.Vector3()), centre = box.getCenter(new THREE.Vector3());
    const t = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
    const dist = Math.max(size.y / (2 * t), size.x / (2 * t * camera.aspect)) / 0.92 + size.z / 2;
    camera.near = dist / 100; camera.far = dist * 10;
    camera.position.copy(centre).add(new THREE.Vector3(0, 0, dist));
    camera.updateProjectionMatrix();
    controls.target.copy(centre);
    controls.update();
  }

  let drawing = false;
  let firstShown = false;
  function draw() {            // one frame on the next animation frame, flagged once presented
    window.wmReady = false;
    if (drawing) return;
    drawing = true;
    requestAnimationFrame(() => {
      drawing = false;
      renderer.render(scene, camera);
      requestAnimationFrame(() => requestAnimationFrame(() => {
        if (drawing) return;   // a newer change is pending
        window.wmReady = true;
        if (!firstShown) {
          firstShown = true;
          window.wmReadyMs = performance.now();
          document.getElementById('wm-status').hidden = true;
          document.body.dataset.state = 'ready';
        }
      }));
    });
  }

  let shownSize = '';
  function resize() {
    const w = Math.max(1, host.clientWidth), h = Math.max(1, host.clientHeight);
    if (shownSize === w + 'x' + h) return;   // the observer's first call: nothing changed
    shownSize = w + 'x' + h;
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    if (!firstShown) frame(); else camera.updateProjectionMatrix();
    draw();
  }

  const inputs = [...document.querySelectorAll('#wm-sliders input[type="range"][data-b]')];
  function show(input) {
    input.nextElementSibling.textContent = Number(input.value).toFixed(2);
  }
  for (const input of inputs) {
    input.addEventListener('input', () => {
      weights[input.dataset.b] = parseFloat(input.value);
      show(input);
      update();
      draw();
    });
  }
  const on = document.getElementById('wm-on');
  on.addEventListener('change', () => { uniforms.wmOn.value = on.checked ? 1 : 0; draw(); });
  document.getElementById('wm-reset').addEventListener('click', () => {
    for (const input of inputs) { input.value = 0; show(input); weights[input.dataset.b] = 0; }
    on.checked = true; uniforms.wmOn.value = 1;
    update();
    frame();
    draw();
  });
  controls.addEventListener('change', draw);
  new ResizeObserver(resize).observe(host);
  window.wmSet = (b, w) => {
    weights[b] = w;
    const input = inputs.find((i) => i.dataset.b === b);
    if (input) { input.value = w; show(input); }
    update();
    draw();
  };
  if (cfg.track) playTrack(cfg.track, weights, inputs, show, update, draw);
  resize();
}

function playTrack(track, weights, inputs, show, update, draw) {
  const out = document.getElementById('wm-frame');
  const box = document.getElementById('wm-play');
  let playing = false, start = performance.now();
  window.wmFrame = -1;
  function showFrame(i) {
    track.names.forEach((b, j) => {
      weights[b] = track.weights[i][j];
      const input = inputs.find((x) => x.dataset.b === b);
      if (input) { input.value = weights[b]; show(input); }
    });
    update();
    window.wmFrame = i;
    out.textContent = `${i + 1}/${track.weights.length}`;
    out.title = track.timecodes[i];
    draw();
  }
  function tick() {
    if (!playing) return;
    const i = Math.floor((performance.now() - start) * track.fps / 1000) % track.weights.length;
    if (i !== window.wmFrame) showFrame(i);
    requestAnimationFrame(tick);
  }
  window.wmPlay = (on) => {
    const was = playing;
    playing = on; box.checked = on;
    start = performance.now() - Math.max(window.wmFrame, 0) * 1000 / track.fps;
    if (on && !was) requestAnimationFrame(tick);
  };
  window.wmShowFrame = (i) => { window.wmPlay(false); showFrame(i); };
  box.addEventListener('change', () => window.wmPlay(box.checked));
  window.wmPlay(true);
}

main().catch((e) => window.wmFail(e));
