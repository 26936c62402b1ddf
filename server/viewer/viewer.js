// srd viewer (docs/viewer.md): a gallery of the stored shapes, a shape's Retrieve hits, and a
// match drawn as the paper's Figure 8 — the target coloured by position, each source vertex
// taking its image's colour through the dense map — with the extreme points joined across and
// the SRD of a chosen extreme tuple as a k×k heat map. Everything comes from srd-server's JSON API
// (/api/...), through the same service code as the gRPC calls.
//
// Deep links: /?match=A,B[&chirality=same|mirror|any], /?retrieve=ID[&chirality=...].
// A token (servers with --auth-token-file): /#token=TOKEN, kept in sessionStorage (index.html).
// When a view is drawn, <body> carries data-state="rendered" and data-rendered-ms (ms since the
// navigation started), which the headless-browser test reads.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const CHIRALITIES = ['same', 'mirror', 'any'];
const PALETTE = [0xe6194b, 0x3cb44b, 0x4363d8, 0xf58231, 0x911eb4, 0x42d4f4, 0xf032e6, 0xbfef45,
                 0x469990, 0x9a6324, 0x800000, 0x808000, 0x000075, 0xa9a9a9];

function status(text) { $('status').textContent = text; }

async function fetchApi(path, binary = false) {
  const token = sessionStorage.getItem('srd-token');
  const early = window.srdPrefetch && window.srdPrefetch.get(path);  // started by index.html
  if (early) window.srdPrefetch.delete(path);
  const response = await (early || fetch(path, { headers: token ? { Authorization: `Bearer ${token}` } : {} }));
  if (!response.ok) {
    let reason = response.statusText;
    try { reason = (await response.json()).error; } catch (e) { /* not JSON */ }
    throw new Error(`${path}: ${response.status} ${reason}`);
  }
  return binary ? response.arrayBuffer() : response.json();
}

// The binary mesh of /api/shapes/{id}/mesh (server/http_api.hpp): positions, faces and the
// prepared -> input vertex map, with its inverse (input -> prepared, -1 when dropped).
async function loadMesh(id) {
  const buffer = await fetchApi(`/api/shapes/${encodeURIComponent(id)}/mesh`, true);
  const header = new Uint32Array(buffer, 0, 4);
  if (header[0] !== 0x4d445253 || header[1] !== 1) throw new Error(`${id}: not an SRDM v1 mesh`);
  const nv = header[2], nf = header[3];
  const positions = new Float32Array(buffer, 16, 3 * nv);
  const faces = new Uint32Array(buffer, 16 + 12 * nv, 3 * nf);
  const inputVertex = new Int32Array(buffer, 16 + 12 * nv + 12 * nf, nv);
  let maxInput = 0;
  for (let i = 0; i < nv; ++i) maxInput = Math.max(maxInput, inputVertex[i]);
  const prepared = new Int32Array(maxInput + 1).fill(-1);
  for (let i = 0; i < nv; ++i) prepared[inputVertex[i]] = i;
  return { id, nv, nf, positions, faces, inputVertex, prepared };
}

function bounds(positions) {
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < positions.length; i += 3)
    for (let c = 0; c < 3; ++c) { lo[c] = Math.min(lo[c], positions[i + c]); hi[c] = Math.max(hi[c], positions[i + c]); }
  return { lo, hi, size: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]] };
}

// Per-vertex colours by position: x, y, z over the bounding box to r, g, b (the paper's Figure 8).
function positionColours(mesh) {
  const { lo, size } = bounds(mesh.positions);
  const colours = new Float32Array(3 * mesh.nv);
  for (let i = 0; i < 3 * mesh.nv; ++i) {
    const c = i % 3;
    colours[i] = 0.15 + 0.8 * (mesh.positions[i] - lo[c]) / (size[c] || 1);
  }
  return colours;
}

// The vertical axis of the page: ?up=x|y|z, or the mesh's longest extent (a standing body's height).
function upAxis(meshes) {
  const axis = params.get('up');
  if (['x', 'y', 'z'].includes(axis)) return 'xyz'.indexOf(axis);
  const size = [0, 0, 0];
  for (const m of meshes) bounds(m.positions).size.forEach((v, c) => { size[c] = Math.max(size[c], v); });
  return size.indexOf(Math.max(...size));
}

// Turns `object` so that axis `up` (0, 1, 2) points up the screen (+y), facing +z.
function stand(object, up) {
  if (up === 2) object.rotation.set(-Math.PI / 2, 0, 0);
  else if (up === 0) object.rotation.set(0, 0, Math.PI / 2);
  object.updateMatrixWorld(true);
}

// Places `objects` left to right with gaps of `gap` times the widest, centred at the origin.
function layOut(objects, gap = 0.25) {
  const boxes = objects.map((o) => new THREE.Box3().setFromObject(o));
  const widest = Math.max(...boxes.map((b) => b.max.x - b.min.x));
  let x = 0;
  objects.forEach((o, i) => {
    o.position.x += x - boxes[i].min.x;
    o.updateMatrixWorld(true);
    x += boxes[i].max.x - boxes[i].min.x + gap * widest;
  });
  const shift = -x / 2;
  const all = new THREE.Box3();
  for (const o of objects) {
    o.position.x += shift;
    o.updateMatrixWorld(true);
    all.union(new THREE.Box3().setFromObject(o));
  }
  return all;
}

function geometryOf(mesh, colours) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(mesh.positions, 3));
  g.setAttribute('color', new THREE.BufferAttribute(colours, 3));
  g.setIndex(new THREE.BufferAttribute(mesh.faces, 1));
  g.computeVertexNormals();
  return g;
}

// One canvas, one scene, orbit controls, lights; render on demand; labels follow their anchors.
class Stage {
  constructor(canvas, labels) {
    this.canvas = canvas;
    this.labels = labels;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0xffffff);
    this.scene = new THREE.Scene();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
    this.camera = new THREE.PerspectiveCamera(35, 1, 0.01, 100);
    this.camera.add(new THREE.DirectionalLight(0xffffff, 1.4));
    this.scene.add(this.camera);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener('change', () => this.render());
    this.anchors = [];
    new ResizeObserver(() => this.resize()).observe(canvas);
  }
  resize() {
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    if (!w || !h) return;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }
  frame(box) {  // look at the box from the front (+z), all of it in view
    const centre = new THREE.Vector3(), size = new THREE.Vector3();
    box.getCenter(centre);
    box.getSize(size);
    const fov = THREE.MathUtils.degToRad(this.camera.fov);
    const aspect = this.canvas.clientWidth / Math.max(1, this.canvas.clientHeight);
    const distance = 1.15 * Math.max(size.y / 2 / Math.tan(fov / 2), size.x / 2 / Math.tan(fov / 2) / aspect) + size.z;
    this.camera.position.set(centre.x, centre.y, centre.z + distance);
    this.camera.near = distance / 100;
    this.camera.far = distance * 10;
    this.controls.target.copy(centre);
    this.camera.updateProjectionMatrix();
    this.controls.update();
  }
  label(text, position, className = 'label') {
    const div = document.createElement('div');
    div.className = className;
    div.textContent = text;
    this.labels.appendChild(div);
    this.anchors.push({ div, position });
  }
  render() {
    this.renderer.render(this.scene, this.camera);
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight, v = new THREE.Vector3();
    for (const { div, position } of this.anchors) {
      v.copy(position).project(this.camera);
      div.style.left = `${(v.x + 1) / 2 * w}px`;
      div.style.top = `${(1 - v.y) / 2 * h}px`;
    }
  }
}

function rendered(view) {
  document.body.dataset.state = 'rendered';
  document.body.dataset.view = view;
  document.body.dataset.renderedMs = performance.now().toFixed(0);
  status(`drawn in ${document.body.dataset.renderedMs} ms`);
}

function fail(error) {
  document.body.dataset.state = 'error';
  for (const s of document.querySelectorAll('main > section')) s.hidden = s.id !== 'view-error';
  $('error-text').textContent = String(error.message || error);
  status('error');
}

function fmt(x, digits = 4) { return x === null || x === undefined ? '—' : Number(x).toPrecision(digits); }

function decisionCell(decision, margin) {
  const td = document.createElement('td');
  td.className = `decision-${decision}`;
  td.textContent = decision;
  return [td, margin === null ? '—' : fmt(margin, 3)];
}

function row(cells) {
  const tr = document.createElement('tr');
  for (const c of cells) {
    if (c instanceof HTMLTableCellElement) { tr.appendChild(c); continue; }
    const td = document.createElement('td');
    if (c instanceof Node) td.appendChild(c);
    else td.textContent = c;
    tr.appendChild(td);
  }
  return tr;
}

function link(text, href) {
  const a = document.createElement('a');
  a.href = href;
  a.textContent = text;
  return a;
}

function chiralityToggles(container, current, onPick) {
  container.replaceChildren();
  for (const c of CHIRALITIES) {
    const b = document.createElement('button');
    b.textContent = c;
    b.setAttribute('aria-pressed', String(c === current));
    b.addEventListener('click', () => onPick(c));
    container.appendChild(b);
  }
}

async function gallery() {
  const { shapes, total } = await fetchApi('/api/shapes');
  $('shape-count').textContent = `(${total})`;
  const list = $('shape-list');
  list.replaceChildren();
  for (const s of shapes) {
    const li = document.createElement('li');
    li.dataset.shape = s.id;
    li.appendChild(link(s.id, `/?retrieve=${encodeURIComponent(s.id)}`));
    const small = document.createElement('small');
    small.textContent = `${s.num_vertices} vertices, ${s.num_extreme} extreme${s.has_dense_data ? '' : ', no dense data'}`;
    li.appendChild(small);
    list.appendChild(li);
  }
  for (const select of [$('match-source'), $('match-target')]) {
    select.replaceChildren(...shapes.map((s) => new Option(s.id, s.id)));
  }
  if (shapes.length > 1) $('match-target').selectedIndex = 1;
  $('match-form').addEventListener('submit', (e) => {
    e.preventDefault();
    location.search = `?match=${encodeURIComponent($('match-source').value)},${encodeURIComponent($('match-target').value)}`;
  });
  return shapes;
}

function home(shapes) {
  $('view-home').hidden = false;
  $('where').textContent = 'gallery';
  const cards = $('cards');
  for (const s of shapes) {
    const card = document.createElement('div');
    card.className = 'card';
    card.append(link(s.id, `/?retrieve=${encodeURIComponent(s.id)}`), document.createElement('br'),
                `${s.num_vertices} vertices · ${s.num_faces} faces · ${s.num_sparse} sparse · ${s.num_extreme} extreme`);
    cards.appendChild(card);
  }
  rendered('home');
}

// Colours of the source: each source prepared vertex p takes the colour of the target prepared
// vertex its input vertex maps to (dense map in input ids); grey where there is none.
function pulledBackColours(source, target, targetColours, dense) {
  const colours = new Float32Array(3 * source.nv).fill(0.55);
  if (!dense) return colours;
  for (let p = 0; p < source.nv; ++p) {
    const j = dense[source.inputVertex[p]];
    const q = j >= 0 && j < target.prepared.length ? target.prepared[j] : -1;
    if (q < 0) continue;
    colours[3 * p] = targetColours[3 * q];
    colours[3 * p + 1] = targetColours[3 * q + 1];
    colours[3 * p + 2] = targetColours[3 * q + 2];
  }
  return colours;
}

function vertexPosition(mesh, inputId) {
  const p = mesh.prepared[inputId];
  return new THREE.Vector3(mesh.positions[3 * p], mesh.positions[3 * p + 1], mesh.positions[3 * p + 2]);
}

function heatmap(canvas, srd, scale) {
  const k = srd.length;
  canvas.width = k;
  canvas.height = k;
  const ctx = canvas.getContext('2d');
  const image = ctx.createImageData(k, k);
  for (let i = 0; i < k; ++i)
    for (let j = 0; j < k; ++j) {
      const t = Math.min(1, srd[i][j] / (scale || 1));  // white -> dark blue
      const o = 4 * (i * k + j);
      image.data[o] = 255 * (1 - t) + 20 * t;
      image.data[o + 1] = 255 * (1 - t) + 40 * t;
      image.data[o + 2] = 255 * (1 - t) + 120 * t;
      image.data[o + 3] = 255;
    }
  ctx.putImageData(image, 0, 0);
}

async function matchView(sourceId, targetId) {
  const chirality = CHIRALITIES.includes(params.get('chirality')) ? params.get('chirality') : 'same';
  $('view-match').hidden = false;
  $('where').textContent = `match ${sourceId} → ${targetId}`;
  chiralityToggles($('match-chirality'), chirality, (c) => {
    location.search = `?match=${encodeURIComponent(sourceId)},${encodeURIComponent(targetId)}&chirality=${c}`;
  });
  status('matching…');
  const q = `source=${encodeURIComponent(sourceId)}&target=${encodeURIComponent(targetId)}&chirality=${chirality}`;
  const [match, source, target, sourceInfo, targetInfo] = await Promise.all([
    fetchApi(`/api/match?${q}`), loadMesh(sourceId), loadMesh(targetId),
    fetchApi(`/api/shapes/${encodeURIComponent(sourceId)}`), fetchApi(`/api/shapes/${encodeURIComponent(targetId)}`)]);

  document.body.dataset.fetchedMs = performance.now().toFixed(0);
  const stage = new Stage($('match-canvas'), $('match-labels'));
  const targetColours = positionColours(target);
  const material = new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide });
  const sourceMesh = new THREE.Mesh(geometryOf(source, pulledBackColours(source, target, targetColours, match.dense)), material);
  const targetMesh = new THREE.Mesh(geometryOf(target, targetColours), material);
  const up = upAxis([source, target]);
  stand(sourceMesh, up);
  stand(targetMesh, up);
  stage.scene.add(sourceMesh, targetMesh);

  // Extreme points: a marker each side (children of the meshes), joined across, numbered.
  const sb = bounds(source.positions), tb = bounds(target.positions);
  const radius = 0.018 * Math.max(...sb.size, ...tb.size);
  const sphere = new THREE.SphereGeometry(radius, 16, 12);
  const markers = [];
  const tbody = $('extreme-pairs').tBodies[0];
  tbody.replaceChildren();
  match.extreme.forEach(([s, t], i) => {
    const colour = new THREE.Color(PALETTE[i % PALETTE.length]);
    const ends = [[sourceMesh, source, s], [targetMesh, target, t]].map(([object, mesh, id]) => {
      const marker = new THREE.Mesh(sphere, new THREE.MeshBasicMaterial({ color: colour }));
      marker.position.copy(vertexPosition(mesh, id));
      object.add(marker);
      return marker;
    });
    markers.push({ ends, colour, i });
    const tr = row([String(i), String(s), String(t)]);
    tr.dataset.pair = `${s},${t}`;
    tbody.appendChild(tr);
  });
  const box = layOut([sourceMesh, targetMesh]);
  const linePoints = [], lineColours = [];
  for (const { ends, colour, i } of markers) {
    const [a, b] = ends.map((m) => m.getWorldPosition(new THREE.Vector3()));
    linePoints.push(a, b);
    lineColours.push(colour.r, colour.g, colour.b, colour.r, colour.g, colour.b);
    stage.label(String(i), a);
    stage.label(String(i), b);
  }
  const lines = new THREE.BufferGeometry().setFromPoints(linePoints);
  lines.setAttribute('color', new THREE.Float32BufferAttribute(lineColours, 3));
  stage.scene.add(new THREE.LineSegments(lines, new THREE.LineBasicMaterial({ vertexColors: true })));
  for (const [object, name] of [[sourceMesh, `source ${sourceId}`], [targetMesh, `target ${targetId}`]]) {
    const b = new THREE.Box3().setFromObject(object);
    stage.label(name, new THREE.Vector3((b.min.x + b.max.x) / 2, b.min.y, (b.min.z + b.max.z) / 2), 'caption');
  }
  stage.resize();
  stage.frame(box);
  stage.render();

  const summary = $('match-summary');
  summary.replaceChildren();
  const [decisionTd, marginText] = decisionCell(match.decision, match.chirality_margin);
  for (const [k, v] of [['source', `${sourceId} (${source.nv} vertices)`], ['target', `${targetId} (${target.nv} vertices)`],
                        ['chirality', chirality], ['cost', fmt(match.cost)], ['distortion', fmt(match.distortion)],
                        ['mirrored', String(match.mirrored)], ['decision', decisionTd], ['margin', marginText],
                        ['SRD decided', String(match.srd_decided)], ['match (server)', `${fmt(match.match_ms, 3)} ms`],
                        ['API', `${fmt(match.api_ms, 3)} ms`], ['warnings', match.warnings.join('; ') || 'none']])
    summary.appendChild(row([k, v]));
  summary.dataset.mirrored = String(match.mirrored);
  rendered('match');

  // The SRD of a cyclic extreme tuple of the source and of its image on the target.
  const m = sourceInfo.tuple_srd_points;
  const select = $('tuple-select');
  if (m < 4) {
    select.replaceChildren(new Option('fewer than 4 extreme points', ''));
    return;
  }
  select.replaceChildren(...Array.from({ length: m }, (_, i) => new Option(`T${i}`, String(i))));
  const sourcePosition = new Map(sourceInfo.extreme.map((e) => [e.input_vertex, e.index]));
  const targetPosition = new Map(targetInfo.extreme.map((e) => [e.input_vertex, e.index]));
  const image = new Map(match.extreme.map(([s, t]) => [sourcePosition.get(s), targetPosition.get(t)]));
  const showTuple = async () => {
    const s = await fetchApi(`/api/shapes/${encodeURIComponent(sourceId)}/srd?tuple=${select.value}`);
    const mapped = s.tuple.map((p) => image.get(p));
    let t = null;
    if (mapped.every((p) => p !== undefined && p < targetInfo.tuple_srd_points) && new Set(mapped).size === 4)
      t = await fetchApi(`/api/shapes/${encodeURIComponent(targetId)}/srd?tuple=${mapped.join(',')}`);
    const scale = Math.max(...s.srd.flat(), ...(t ? t.srd.flat() : []));
    heatmap($('srd-source'), s.srd, scale);
    $('srd-source-caption').textContent = `source (${s.tuple.join(',')}), ${s.bins}×${s.bins}`;
    if (t) {
      heatmap($('srd-target'), t.srd, scale);
      $('srd-target-caption').textContent = `target image (${t.tuple.join(',')})`;
    } else {
      $('srd-target').getContext('2d').clearRect(0, 0, 160, 160);
      $('srd-target-caption').textContent = 'target: the tuple is not matched whole';
    }
  };
  select.addEventListener('change', () => showTuple().catch(fail));
  await showTuple();
}

async function retrieveView(queryId) {
  const chirality = CHIRALITIES.includes(params.get('chirality')) ? params.get('chirality') : 'same';
  const k = Number(params.get('k')) || 8;
  $('view-retrieve').hidden = false;
  $('where').textContent = `retrieve ${queryId}`;
  chiralityToggles($('retrieve-chirality'), chirality, (c) => {
    location.search = `?retrieve=${encodeURIComponent(queryId)}&chirality=${c}`;
  });
  status('retrieving…');
  const result = await fetchApi(`/api/retrieve?query=${encodeURIComponent(queryId)}&k=${k}&chirality=${chirality}`);
  const tbody = $('hits').tBodies[0];
  tbody.replaceChildren();
  result.hits.forEach((h, i) => {
    const [decisionTd, marginText] = decisionCell(h.decision, h.chirality_margin);
    const tr = row([String(i + 1),
                    link(h.id, `/?match=${encodeURIComponent(queryId)},${encodeURIComponent(h.id)}&chirality=${chirality}`),
                    fmt(h.score, 3), fmt(h.srd_cost, 3), h.mirrored ? 'yes' : 'no', decisionTd, marginText]);
    tr.title = `distortion ${fmt(h.distortion, 3)}, prefilter distance ${fmt(h.prefilter_distance, 3)}`;
    tr.dataset.hit = h.id;
    tbody.appendChild(tr);
  });
  $('retrieve-summary').textContent =
    `${result.considered} shapes considered, ${result.reranked} reranked by match cost (chirality ${chirality}).`;

  // The query and its hits side by side, in rank order, each coloured by its own position.
  const shown = [queryId, ...result.hits.slice(0, 5).map((h) => h.id)];
  const meshes = await Promise.all(shown.map(loadMesh));
  const stage = new Stage($('retrieve-canvas'), $('retrieve-labels'));
  const material = new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide });
  const up = upAxis(meshes);
  const objects = meshes.map((mesh) => {
    const object = new THREE.Mesh(geometryOf(mesh, positionColours(mesh)), material);
    stand(object, up);
    stage.scene.add(object);
    return object;
  });
  const box = layOut(objects, 0.15);
  objects.forEach((object, i) => {
    const b = new THREE.Box3().setFromObject(object);
    const hit = result.hits[i - 1];
    stage.label(i === 0 ? `query ${meshes[i].id}` : `#${i}: ${meshes[i].id}${hit.decision === 'undecided' ? '' : ` (${hit.decision})`}`,
                new THREE.Vector3((b.min.x + b.max.x) / 2, b.min.y, (b.min.z + b.max.z) / 2), 'caption');
  });
  stage.resize();
  stage.frame(box);
  stage.render();
  rendered('retrieve');
}

async function main() {
  document.body.dataset.scriptMs = performance.now().toFixed(0);
  try {
    const shapes = await gallery();
    if (params.has('match')) {
      const ids = params.get('match').split(',');
      if (ids.length !== 2 || !ids[0] || !ids[1]) throw new Error('?match= needs two ids: ?match=A,B');
      await matchView(ids[0], ids[1]);
    } else if (params.has('retrieve')) {
      await retrieveView(params.get('retrieve'));
    } else {
      home(shapes);
    }
  } catch (error) {
    fail(error);
  }
}

main();
