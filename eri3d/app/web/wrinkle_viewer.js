// Wrinkle-map slider viewer: a GLB from eri3d.texture.wrinkle_export, its morph targets
// and its ERI wrinkle maps driven live by the same sliders. Per fragment:
//   albedo' = albedo * exp(sum_i s_i * logR_i),  logR decoded as extras.eri3d_wrinkle_maps says.
// Exposes window.wmReady (first frame drawn), window.wmSet(name, weight) and window.wmMesh
// (the loaded THREE.Mesh: its decoded morph attributes) for tests. With cfg.track (eri3d
// animate --preview) it plays a blendshape track, every name's weight set per frame at
// cfg.track.fps, looping: window.wmFrame is the frame shown, window.wmPlay(bool) starts
// and stops it, window.wmShowFrame(i) shows one frame (stopped).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const cfg = JSON.parse(document.getElementById('wm-data').textContent);
const bytes = Uint8Array.from(atob(cfg.glb), (c) => c.charCodeAt(0));
const gltf = await new GLTFLoader().parseAsync(bytes.buffer, '');
const desc = gltf.parser.json.extras.eri3d_wrinkle_maps;
let mesh = null;
gltf.scene.traverse((o) => { if (o.isMesh && !mesh) mesh = o; });
window.wmMesh = mesh;
const texIdx = [...new Set(desc.maps.map((m) => m.gltf_texture))].sort((a, b) => a - b);
const wrinkleTex = await Promise.all(texIdx.map((i) => gltf.parser.getDependency('texture', i)));
for (const t of wrinkleTex) { t.colorSpace = THREE.NoColorSpace; t.needsUpdate = true; }
const nSlots = wrinkleTex.length * 3;
const exps = new Float32Array(nSlots);
const slotOf = {};
desc.maps.forEach((m) => {
  const slot = texIdx.indexOf(m.gltf_texture) * 3 + 'rgb'.indexOf(m.channel);
  (slotOf[m.blendshape] = slotOf[m.blendshape] || []).push({ slot, gain: m.gain });
});
const old = mesh.material;
const mat = new THREE.MeshLambertMaterial({ map: old.map });
const uniforms = { wmS: { value: exps }, wmOn: { value: 1.0 } };
wrinkleTex.forEach((t, k) => { uniforms['wm' + k] = { value: t }; });
mat.onBeforeCompile = (shader) => {
  Object.assign(shader.uniforms, uniforms);
  let decl = `uniform float wmS[${nSlots}];\nuniform float wmOn;\n`;
  let body = 'float wmLog = 0.0; vec3 wmT;\n';
  wrinkleTex.forEach((t, k) => {
    decl += `uniform sampler2D wm${k};\n`;
    body += `wmT = (texture2D(wm${k}, vMapUv).rgb * 255.0 - 128.0) / 127.0;\n`
      + `wmT = sign(wmT) * wmT * wmT * ${desc.decode.log_range.toFixed(6)};\n`
      + `wmLog += dot(wmT, vec3(wmS[${3 * k}], wmS[${3 * k + 1}], wmS[${3 * k + 2}]));\n`;
  });
  shader.fragmentShader = decl + shader.fragmentShader.replace(
    '#include <map_fragment>', `#include <map_fragment>\n${body}diffuseColor.rgb *= mix(1.0, exp(wmLog), wmOn);\n`);
};
mesh.material = mat;

const names = mesh.geometry.userData.targetNames || gltf.parser.json.meshes[0].extras.targetNames;
const dict = {};
names.forEach((n, i) => { dict[n] = i; });
mesh.morphTargetDictionary = dict;
const weights = {};

function update() {
  exps.fill(0);
  for (const [b, w] of Object.entries(weights)) {
    if (dict[b] !== undefined) mesh.morphTargetInfluences[dict[b]] = w;
    for (const { slot, gain } of slotOf[b] || []) {
      exps[slot] = desc.mode === 'saturating' ? Math.min(1, gain * w) : w;
    }
  }
}

const host = document.getElementById('wm-canvas');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(host.clientWidth, host.clientHeight);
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
const camera = new THREE.PerspectiveCamera(20, host.clientWidth / host.clientHeight, 0.05, 10);
camera.position.set(0, 0.01, 0.72);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0.01, 0);
controls.update();

const panel = document.getElementById('wm-sliders');
for (const b of cfg.sliders) {
  const row = document.createElement('label');
  row.innerHTML = `<span>${b}</span><input type="range" min="0" max="1" step="0.01" value="0" data-b="${b}"><output>0.00</output>`;
  const input = row.querySelector('input');
  input.addEventListener('input', () => {
    weights[b] = parseFloat(input.value);
    row.querySelector('output').textContent = weights[b].toFixed(2);
    update();
  });
  panel.appendChild(row);
}
document.getElementById('wm-on').addEventListener('change', (e) => { uniforms.wmOn.value = e.target.checked ? 1 : 0; });

const track = cfg.track;
let playing = !!track, trackStart = performance.now();
window.wmFrame = -1;
function showFrame(i) {
  track.names.forEach((b, j) => {
    weights[b] = track.weights[i][j];
    const input = panel.querySelector(`input[data-b="${b}"]`);
    if (input) { input.value = weights[b]; input.nextElementSibling.textContent = weights[b].toFixed(2); }
  });
  update();
  window.wmFrame = i;
  const out = document.getElementById('wm-frame');
  out.textContent = `${i + 1}/${track.weights.length}`;
  out.title = track.timecodes[i];
}
if (track) {
  const row = document.createElement('label');
  row.innerHTML = '<span>play track</span><input type="checkbox" id="wm-play" checked><output id="wm-frame"></output>';
  panel.prepend(row);
  window.wmPlay = (on) => { playing = on; document.getElementById('wm-play').checked = on; trackStart = performance.now() - Math.max(window.wmFrame, 0) * 1000 / track.fps; };
  window.wmShowFrame = (i) => { window.wmPlay(false); showFrame(i); frames = 0; window.wmReady = false; };
  document.getElementById('wm-play').addEventListener('change', (e) => window.wmPlay(e.target.checked));
}

let frames = 0;
renderer.setAnimationLoop(() => {
  if (track && playing) {
    const i = Math.floor((performance.now() - trackStart) * track.fps / 1000) % track.weights.length;
    if (i !== window.wmFrame) showFrame(i);
  }
  renderer.render(scene, camera);
  if (++frames === 3) window.wmReady = true;
});
window.wmSet = (b, w) => {
  weights[b] = w;
  const input = panel.querySelector(`input[data-b="${b}"]`);
  if (input) { input.value = w; input.nextElementSibling.textContent = w.toFixed(2); }
  update();
  frames = 0; window.wmReady = false;
};
document.getElementById('wm-status').remove();
