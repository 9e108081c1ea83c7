// The Replay view: a recorded episode of /jobs/{id}/episodes drawn in 3D with three.js — the
// tray pad, the needle arc, the two jaws at the tool tip, the goals — with play/pause and a
// time slider. Scene units are metres in the task frame (z up, origin at the pad's top centre).
//
// The recording (sim/env.h): {"task", "grasp", "seed", "dt_s", "goal_needle", "goal_place",
// "steps": [{"tip_pos", "tip_yaw", "jaw_angle", "needle_pos", "needle_quat" (w, x, y, z),
// "reward", "success"}]}; needle_pos is the needle point (the arc's midpoint) and a recording
// may add "needle_centre" (the arc's centre). Between recorded steps the pose is interpolated.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

import { Get, GetAll } from './api.js';
import { EvaluationKinds, HasEpisodes, ListFrom, ReadEpisodes, ReadJob } from './model.js';
import { h } from './util.js';

const kPad = { x: 0.101, y: 0.17, z: 0.0052 };
const kNeedleRadiusM = 0.02;
const kWireRadiusM = 0.0006;
const kJawLengthM = 0.01;
const kPlaceToleranceM = 0.005;

// The tool: a shaft and two jaws hinged kJawLengthM above the tip, opening in the yaw plane.
function BuildTool() {
  const tool = new THREE.Group();
  const steel = new THREE.MeshStandardMaterial({ color: 0x8a939b, metalness: 0.6, roughness: 0.4 });
  const shaft = new THREE.Mesh(new THREE.CylinderGeometry(0.0025, 0.0025, 0.06, 16), steel);
  shaft.rotation.x = Math.PI / 2;
  shaft.position.z = kJawLengthM + 0.03;
  tool.add(shaft);
  const jaws = [0, 1].map(() => {
    const hinge = new THREE.Group();
    hinge.position.z = kJawLengthM;
    const jaw = new THREE.Mesh(
      new THREE.BoxGeometry(0.0015, 0.0025, kJawLengthM),
      new THREE.MeshStandardMaterial({ color: 0x0072b2 }),
    );
    jaw.position.z = -kJawLengthM / 2;
    hinge.add(jaw);
    tool.add(hinge);
    return hinge;
  });
  return { tool, jaws };
}

// A scene with everything but the changing poses; returns the parts to move.
function BuildScene() {
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f5f7);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.5);
  sun.position.set(0.1, -0.2, 0.3);
  scene.add(sun);

  const pad = new THREE.Mesh(
    new THREE.BoxGeometry(kPad.x, kPad.y, kPad.z),
    new THREE.MeshStandardMaterial({ color: 0xb8c4cc, roughness: 0.9 }),
  );
  pad.position.z = -kPad.z / 2;
  scene.add(pad);
  const grid = new THREE.GridHelper(0.1, 10, 0x8899aa, 0xa8b4be);
  grid.rotation.x = Math.PI / 2;
  grid.position.z = 0.0002;
  scene.add(grid);

  // The needle: a half torus in its body's xy plane around the arc centre; the needle point
  // (arc midpoint) on +y, marked by a small sphere.
  const needle = new THREE.Group();
  needle.add(
    new THREE.Mesh(
      new THREE.TorusGeometry(kNeedleRadiusM, kWireRadiusM * 1.5, 8, 48, Math.PI),
      new THREE.MeshStandardMaterial({ color: 0x555a60, metalness: 0.8, roughness: 0.3 }),
    ),
  );
  const point = new THREE.Mesh(
    new THREE.SphereGeometry(0.0015, 12, 8),
    new THREE.MeshStandardMaterial({ color: 0xd55e00 }),
  );
  point.position.set(0, kNeedleRadiusM, 0);
  needle.add(point);
  scene.add(needle);

  const { tool, jaws } = BuildTool();
  scene.add(tool);

  const goal = new THREE.Mesh(
    new THREE.SphereGeometry(kPlaceToleranceM, 20, 14),
    new THREE.MeshStandardMaterial({ color: 0x009e73, transparent: true, opacity: 0.35 }),
  );
  scene.add(goal);
  const goal_needle = new THREE.Mesh(
    new THREE.OctahedronGeometry(0.0015),
    new THREE.MeshStandardMaterial({ color: 0xcc79a7 }),
  );
  scene.add(goal_needle);
  const trail = new THREE.Line(
    new THREE.BufferGeometry(),
    new THREE.LineDashedMaterial({ color: 0x333333, dashSize: 0.002, gapSize: 0.0015 }),
  );
  scene.add(trail);
  return { scene, needle, tool, jaws, goal, goal_needle, trail };
}

const Lerp = (a, b, t) => a + (b - a) * t;
const Vec = (p) => new THREE.Vector3(p[0], p[1], p[2]);
const Quat = (q) => new THREE.Quaternion(q[1], q[2], q[3], q[0]);

// Puts the scene at time `t` (in steps, fractional between recorded steps).
function Pose(parts, episode, t) {
  const steps = episode.steps;
  const i = Math.min(steps.length - 1, Math.floor(t));
  const j = Math.min(steps.length - 1, i + 1);
  const f = t - i;
  const a = steps[i];
  const b = steps[j];
  parts.tool.position.copy(Vec(a.tip_pos).lerp(Vec(b.tip_pos), f));
  parts.tool.rotation.set(0, 0, Lerp(a.tip_yaw, b.tip_yaw, f));
  const opening = Math.max(0, Lerp(a.jaw_angle, b.jaw_angle, f));
  parts.jaws[0].rotation.set(0, opening / 2, 0);
  parts.jaws[1].rotation.set(0, -opening / 2, 0);
  // The group's origin is the arc centre: recorded as needle_centre, or found from the needle
  // point, which sits at (0, R, 0) in the needle's frame.
  const q = Quat(a.needle_quat).slerp(Quat(b.needle_quat), f);
  const point = Vec(a.needle_pos).lerp(Vec(b.needle_pos), f);
  const centre =
    a.needle_centre && b.needle_centre
      ? Vec(a.needle_centre).lerp(Vec(b.needle_centre), f)
      : point.sub(new THREE.Vector3(0, kNeedleRadiusM, 0).applyQuaternion(q));
  parts.needle.position.copy(centre);
  parts.needle.quaternion.copy(q);
}

function Player(stage, episode) {
  const parts = BuildScene();
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
  stage.append(renderer.domElement);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.001, 2);
  camera.up.set(0, 0, 1);
  camera.position.set(0.1, -0.15, 0.115);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(0, 0, 0.016);
  controls.update();

  parts.goal.position.copy(Vec(episode.goal_place || [0, 0, 0]));
  parts.goal.visible = episode.task !== 'NeedleReach' && !!episode.goal_place;
  parts.goal_needle.position.copy(Vec(episode.goal_needle || [0, 0, 0]));
  parts.goal_needle.visible = !!episode.goal_needle;
  parts.trail.geometry.setFromPoints(episode.steps.map((s) => Vec(s.tip_pos)));
  parts.trail.computeLineDistances();

  const Render = () => renderer.render(parts.scene, camera);
  const Resize = () => {
    const width = Math.max(320, stage.clientWidth);
    const height = Math.round(Math.min(560, Math.max(300, width * 0.6)));
    renderer.setSize(width, height);
    camera.aspect = width / height;
    camera.updateProjectionMatrix();
    Render();
  };
  const observer = new ResizeObserver(Resize);
  observer.observe(stage);
  controls.addEventListener('change', Render);
  Resize();
  return {
    Show(t) {
      Pose(parts, episode, t);
      Render();
    },
    Destroy() {
      observer.disconnect();
      controls.dispose();
      renderer.dispose();
      renderer.domElement.remove();
    },
  };
}

function EpisodeLabel(e, index) {
  const last = e.steps[e.steps.length - 1] || {};
  return `episode ${index + 1} · ${e.task || ''} · seed ${e.seed ?? '–'} · ${e.steps.length} steps · ${last.success ? 'success' : 'no success'}`;
}

// Play/pause, the time slider and the readout around one Player; `t` is in steps.
class Playback {
  constructor(stage, play, slider, readout) {
    Object.assign(this, { stage, play, slider, readout });
    this.player = null;
    this.episode = null;
    this.playing = false;
    this.frame = null;
    this.t = 0;
    play.addEventListener('click', () => (this.playing ? this.Pause() : this.Play()));
    slider.addEventListener('input', () => {
      this.Pause();
      this.Seek(Number(slider.value));
    });
  }

  // Shows `episode` (or nothing) from its first step.
  Load(episode) {
    this.Pause();
    if (this.player) this.player.Destroy();
    this.player = null;
    this.episode = episode || null;
    this.play.disabled = this.slider.disabled = !episode;
    this.stage.dataset.ready = String(!!episode);
    if (!episode) return;
    this.player = Player(this.stage, episode);
    this.slider.max = String(episode.steps.length - 1);
    this.Seek(0);
  }

  Last() {
    return this.episode.steps.length - 1;
  }

  Seek(t) {
    this.t = Math.min(this.Last(), Math.max(0, t));
    const step = Math.floor(this.t);
    const s = this.episode.steps[step];
    this.slider.value = String(step);
    this.player.Show(this.t);
    this.readout.textContent =
      `step ${step} / ${this.Last()} · t ${(step * (this.episode.dt_s || 0.2)).toFixed(1)} s` +
      ` · reward ${s.reward} · ${s.success ? 'success' : 'not yet'}`;
    this.stage.dataset.step = String(step);
  }

  // Plays in real time (one recorded step per dt_s) until the last step or Pause.
  Play() {
    if (this.t >= this.Last()) this.t = 0;
    this.playing = true;
    this.play.textContent = '❚❚ Pause';
    this.stage.dataset.playing = 'true';
    const steps_per_s = 1 / (this.episode.dt_s || 0.2);
    let last = performance.now();
    const Tick = (now) => {
      if (!this.playing) return;
      const elapsed_s = Math.max(0, now - last) / 1000;
      last = now;
      this.Seek(this.t + elapsed_s * steps_per_s);
      if (this.t >= this.Last()) return this.Pause();
      this.frame = requestAnimationFrame(Tick);
    };
    this.frame = requestAnimationFrame(Tick);
  }

  Pause() {
    this.playing = false;
    cancelAnimationFrame(this.frame);
    this.play.textContent = '▶ Play';
    this.stage.dataset.playing = 'false';
  }

  Destroy() {
    this.Load(null);
  }
}

// The page's controls.
function Controls() {
  return {
    job: h('select', { id: 'replay-job', 'aria-label': 'job' }),
    episode: h('select', { id: 'replay-episode', 'aria-label': 'episode' }),
    play: h('button', { id: 'replay-play', type: 'button', disabled: true }, '▶ Play'),
    slider: h('input', {
      id: 'replay-slider',
      type: 'range',
      min: '0',
      max: '0',
      step: '1',
      value: '0',
      disabled: true,
      'aria-label': 'time step',
    }),
    readout: h('span', { id: 'replay-readout', class: 'mono' }, ''),
    stage: h('div', { class: 'stage', id: 'replay-stage' }),
  };
}

// The jobs with recorded episodes (succeeded evaluations, of every kind that evaluates a
// checkpoint: model.js EvaluationKinds), the routed one chosen.
async function FillJobs(select, id, context) {
  try {
    const answers = await Promise.all(
      EvaluationKinds().map((kind) =>
        Get('/jobs', { query: { kind, state: 'succeeded', limit: 200 } }),
      ),
    );
    const jobs = answers
      .flatMap((answer) => ListFrom(answer, 'jobs'))
      .map(ReadJob)
      .filter((j) => HasEpisodes(j) || String(j.id) === id);
    const label = (j) =>
      `#${j.id} ${j.kind}${j.name ? ` ${j.name}` : ''} of checkpoint ${j.spec.checkpoint ?? '?'}`;
    select.replaceChildren(
      h(
        'option',
        { value: '' },
        jobs.length ? '— pick an evaluation —' : 'no recorded episodes yet',
      ),
      ...jobs.map((j) => h('option', { value: String(j.id) }, label(j))),
    );
  } catch (error) {
    context.report(error);
  }
  if (id && ![...select.options].some((o) => o.value === id))
    select.append(h('option', { value: id }, `#${id}`));
  select.value = id;
}

export function Mount(container, route, context) {
  const c = Controls();
  const legend = h(
    'p',
    { class: 'muted legend' },
    'pad (grey) · needle arc with its grasp point (orange dot) · jaws (blue) · place goal (green sphere, 5 mm) · needle goal (pink) · tip path (dashed)',
  );
  container.append(
    h(
      'section',
      { class: 'panel', 'aria-label': 'replay' },
      h('div', { class: 'toolbar' }, h('h1', {}, 'Replay'), c.job, c.episode),
      c.stage,
      h('div', { class: 'player' }, c.play, c.slider, c.readout),
      legend,
    ),
  );
  const playback = new Playback(c.stage, c.play, c.slider, c.readout);
  let episodes = [];

  async function LoadEpisodes(id) {
    playback.Load(null);
    episodes = [];
    if (id) {
      try {
        episodes = ReadEpisodes(await GetAll(`/jobs/${id}/episodes`, 'episodes'));
      } catch (error) {
        context.report(error);
      }
    }
    const options = episodes.length
      ? episodes.map((e, i) => h('option', { value: String(i) }, EpisodeLabel(e, i)))
      : [h('option', { value: '' }, id ? 'no recorded episodes' : '—')];
    c.episode.replaceChildren(...options);
    playback.Load(episodes[0]);
  }

  c.episode.addEventListener('change', () => playback.Load(episodes[c.episode.value]));
  c.job.addEventListener('change', () => {
    history.replaceState(null, '', `#/replay/${c.job.value}`);
    LoadEpisodes(c.job.value);
  });
  const id = route.args[0] || '';
  FillJobs(c.job, id, context).then(() => LoadEpisodes(id));
  return () => playback.Destroy();
}
