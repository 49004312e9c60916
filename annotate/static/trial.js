const $ = (id) => document.getElementById(id);
let state = null, paintedAt = null, busy = false;

async function show(s) {
  state = s;
  if (s.finished) { window.location = '/study/debrief'; return; }
  const label = s.practice ? `practice ${s.idx + 1} of ${s.n_practice}` : `trial ${s.idx - s.n_practice + 1} of ${s.total - s.n_practice}`;
  $('progress').textContent = label;
  $('instruction').textContent = s.instruction;
  $('feedback').textContent = '';
  const img = $('scene');
  const ctx = $('overlay').getContext('2d'); ctx.clearRect(0, 0, $('overlay').width, $('overlay').height);
  paintedAt = null;
  delete img.dataset.ready;
  paintedAt = await paintedAfterLoad(img, s.image_url);
  img.dataset.ready = String(s.idx);  // tests and screen readers can tell the trial is live
  busy = false;
}

$('scene').addEventListener('pointerdown', async (ev) => {
  if (busy || paintedAt === null || !state || state.finished) return;
  busy = true;
  const rt = performance.now() - paintedAt;
  const img = $('scene'), r = img.getBoundingClientRect();
  const x = (ev.clientX - r.left) * img.naturalWidth / r.width;
  const y = (ev.clientY - r.top) * img.naturalHeight / r.height;
  try {
    const reply = await api('/api/study/answer', {idx: state.idx, x, y, rt_ms: Math.round(rt * 10) / 10});
    if (reply.feedback) {
      drawBoxes(img, $('overlay'), [[reply.feedback.target_bbox, reply.feedback.correct ? '#2e7d32' : '#c62828', 4]]);
      $('feedback').textContent = reply.feedback.correct ? 'Correct!' : 'Not that one: the framed object was meant.';
      $('continue').hidden = false;
      $('continue').onclick = () => { $('continue').hidden = true; show(reply.next); };
    } else {
      await show(reply.next);
    }
  } catch (e) { $('feedback').textContent = e.message; busy = false; }
});

api('/api/study/state').then(show).catch((e) => { $('progress').textContent = e.message; });
