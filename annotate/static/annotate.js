let current = null;
const $ = (id) => document.getElementById(id);

async function next() {
  $('message').textContent = '';
  const t = await api('/api/annotate/next', {});
  if (t.finished) { $('task').hidden = true; $('finished').hidden = false; $('progress').textContent = 'done'; return; }
  current = t;
  $('progress').textContent = `${t.done + 1} of ${t.quota}`;
  $('source-name').textContent = t.source_name;
  $('text').value = '';
  await paintedAfterLoad($('scene'), t.image_url);
  drawBoxes($('scene'), $('overlay'), [[t.source_bbox, '#00bcd4', 3], [t.target_bbox, '#ff00dd', 3]]);
  $('scene').dataset.ready = String(t.assignment_id);
  $('task').hidden = false;
  $('text').focus();
}

async function submit() {
  if (!current) return;
  try {
    await api('/api/annotate/submit', {assignment_id: current.assignment_id, text: $('text').value});
    await next();
  } catch (e) { $('message').textContent = e.message; }
}

async function skip() {
  if (!current) return;
  try {
    await api('/api/annotate/skip', {assignment_id: current.assignment_id, reason: $('skip-reason').value});
    await next();
  } catch (e) { $('message').textContent = e.message; }
}

$('submit').addEventListener('click', submit);
$('skip').addEventListener('click', skip);
$('text').addEventListener('keydown', (ev) => {
  if (ev.key === 'Enter' && (ev.ctrlKey || ev.metaKey)) { ev.preventDefault(); submit(); }
});
next().catch((e) => { $('progress').textContent = e.message; });
