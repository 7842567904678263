// eri3d mesh viewer: mounts every <div class="eri3d-viewer"> on the page.
// ES module; 'three' and 'three/addons/...' are resolved through an import map
// whose entries are data: URLs (works from file://, nothing is fetched).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

export function decodeBase64(b64) {
  if (typeof Uint8Array.fromBase64 === 'function') return Uint8Array.fromBase64(b64);
  const bin = atob(b64);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

// Software WebGL (SwiftShader, llvmpipe) pays about a second per frame for 4x MSAA on a
// face-sized canvas; a GPU pays nothing. So: antialiasing unless the renderer is software.
let software = null;
export function softwareWebGL() {
  if (software === null) {
    software = false;
    try {
      const gl = document.createElement('canvas').getContext('webgl2');
      const info = gl && gl.getExtension('WEBGL_debug_renderer_info');
      const name = gl ? String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER)) : '';
      software = /SwiftShader|llvmpipe|softpipe|Software/i.test(name);
    } catch (e) { /* no WebGL: the renderer itself reports it */ }
  }
  return software;
}

export function makeRenderer(options = {}) {
  return new THREE.WebGLRenderer({ antialias: !softwareWebGL(), ...options });
}

// base64 text -> ArrayBuffer; 'gzip+base64' (eri3d.app.viewer.packed) is inflated by the
// browser's own DecompressionStream (no fetch: works from file://)
export async function inflate(b64, encoding) {
  const bytes = decodeBase64(b64);
  if (encoding !== 'gzip+base64') return bytes.buffer;
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('gzip'));
  return new Response(stream).arrayBuffer();
}

// GLBs from this toolkit are never metallic; glTF's default metallicFactor
// (1.0, also used by GLTFLoader's default material) renders black without an
// environment map, and meshes exported without normals would be flat-shaded.
function prepareModel(root, forceDielectric) {
  root.traverse((obj) => {
    if (!obj.isMesh) return;
    const geom = obj.geometry;
    const mats = Array.isArray(obj.material) ? obj.material : [obj.material];
    if (!geom.attributes.normal) {
      geom.computeVertexNormals();
      for (const m of mats) { m.flatShading = false; m.needsUpdate = true; }
    }
    for (const m of mats) {
      if (forceDielectric && m.isMeshStandardMaterial && !m.metalnessMap) m.metalness = 0;
    }
  });
}

function unlitCopy(root) {
  const copy = root.clone(true);
  copy.traverse((obj) => {
    if (!obj.isMesh) return;
    const conv = (m) => new THREE.MeshBasicMaterial({
      map: m.map || null, color: m.color ? m.color.clone() : 0xffffff,
      vertexColors: m.vertexColors, side: m.side,
      transparent: m.transparent, opacity: m.opacity, alphaTest: m.alphaTest,
    });
    obj.material = Array.isArray(obj.material) ? obj.material.map(conv) : conv(obj.material);
  });
  return copy;
}

function mount(el) {
  if (el.dataset.state) return;
  try {
    mountViewer(el);
  } catch (e) {
    el.dataset.state = 'error';
    const status = el.querySelector('.eri3d-status');
    if (status) { status.hidden = false; status.textContent = '3D view failed: ' + e; }
    console.error('eri3d viewer:', e);
  }
}

function mountViewer(el) {
  el.dataset.state = 'loading';
  const cfg = JSON.parse(el.querySelector('script.eri3d-viewer-data').textContent);
  const canvasBox = el.querySelector('.eri3d-canvas');
  const status = el.querySelector('.eri3d-status');
  const setStatus = (text) => { status.textContent = text; status.hidden = !text; };

  let renderer;
  try {
    renderer = makeRenderer();
  } catch (e) {
    el.dataset.state = 'error';
    setStatus('3D view unavailable: WebGL could not be started in this browser.');
    console.warn('eri3d viewer: WebGL unavailable', e);
    return;
  }
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  canvasBox.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  scene.background = new THREE.Color(cfg.background);
  const camera = new THREE.PerspectiveCamera(30, 1, 0.01, 100);
  scene.add(camera);
  // soft sky/ground fill plus a key light that follows the camera (a face
  // never turns into its own shadow while orbiting)
  scene.add(new THREE.HemisphereLight(0xffffff, 0x6a6258, 1.0));
  const key = new THREE.DirectionalLight(0xffffff, 2.2);
  key.position.set(-0.5, 0.6, 1.0);
  camera.add(key);
  camera.add(key.target);   // target at the camera origin: light shines along -z of the camera

  const controls = new OrbitControls(camera, renderer.domElement);
  controls.enableDamping = false;

  const loader = new GLTFLoader();
  const cache = new Map();      // label -> Promise<{lit, unlit}>
  let current = null;           // label shown
  let shown = null;             // Object3D in the scene
  let framed = false;
  let frames = 0;
  let unlit = false;

  function render() {
    renderer.render(scene, camera);
    frames += 1;
    el.dataset.frames = String(frames);
  }

  function resize() {
    const w = Math.max(1, canvasBox.clientWidth), h = Math.max(1, canvasBox.clientHeight);
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
  }

  // front view (+z towards the viewer) with the bounding box filling ~85% of the view
  function frame(obj) {
    const box = new THREE.Box3().setFromObject(obj);
    const size = box.getSize(new THREE.Vector3()), center = box.getCenter(new THREE.Vector3());
    const r = Math.max(size.length() / 2, 1e-6);
    const t = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
    const dist = Math.max(size.y / (2 * t), size.x / (2 * t * camera.aspect)) / 0.85 + size.z / 2;
    camera.near = dist / 100; camera.far = dist + r * 50;
    camera.position.copy(center).add(new THREE.Vector3(0, 0, dist));
    camera.up.set(0, 1, 0);
    camera.updateProjectionMatrix();
    controls.target.copy(center);
    controls.minDistance = r * 0.2; controls.maxDistance = dist * 10;
    controls.update();
  }

  function variant(label) {
    if (!cache.has(label)) {
      cache.set(label, inflate(cfg.glbs[label], cfg.encoding).then((buf) => loader.parseAsync(buf, '')).then((gltf) => {
        prepareModel(gltf.scene, cfg.forceDielectric);
        return { lit: gltf.scene, unlit: unlitCopy(gltf.scene) };
      }));
    }
    return cache.get(label);
  }

  async function show(label) {
    current = label;
    el.dataset.state = 'loading';
    setStatus('loading ' + label + ' …');
    let v;
    try {
      v = await variant(label);
    } catch (e) {
      el.dataset.state = 'error';
      setStatus('could not load "' + label + '": ' + e);
      console.error('eri3d viewer: cannot parse GLB', label, e);
      return;
    }
    if (current !== label) return;          // a newer choice won
    if (shown) scene.remove(shown);
    shown = unlit ? v.unlit : v.lit;
    scene.add(shown);
    if (!framed) { frame(shown); framed = true; }
    setStatus('');
    render();
    // flag after the frame has been presented (two animation frames)
    requestAnimationFrame(() => requestAnimationFrame(() => {
      if (current !== label) return;
      el.dataset.variant = label;
      el.dataset.state = 'ready';
      if (!el.dataset.readyMs) el.dataset.readyMs = performance.now().toFixed(0);  // since navigation start
      window.viewerReady = true;
    }));
  }

  controls.addEventListener('change', render);
  new ResizeObserver(resize).observe(canvasBox);
  el.querySelectorAll('input.eri3d-variant').forEach((input) => {
    input.addEventListener('change', () => { if (input.checked) show(input.value); });
  });
  const unlitBox = el.querySelector('input.eri3d-unlit');
  if (unlitBox) unlitBox.addEventListener('change', () => { unlit = unlitBox.checked; show(current); });
  const resetBtn = el.querySelector('button.eri3d-reset');
  if (resetBtn) resetBtn.addEventListener('click', () => { if (shown) { frame(shown); render(); } });

  el.eri3d = { camera, controls, scene, renderer, render };   // handle for tests/debugging
  resize();
  const first = el.querySelector('input.eri3d-variant:checked') || el.querySelector('input.eri3d-variant');
  show(first.value);
}

export function mountAll(root = document) {
  root.querySelectorAll('.eri3d-viewer').forEach(mount);
}
