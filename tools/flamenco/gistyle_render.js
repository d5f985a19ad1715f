// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type "GI Stylise Render": renders a .blend's frames in chunks with the GI Stylise
// engine, `blender -b -y FILE.blend -E GISTYLE --render-output PATH --render-format FORMAT
// --render-frame A..B`, one Flamenco task per chunk. Copy this file into the Flamenco Manager's
// scripts/ folder (beside flamenco-manager.yaml) and restart the Manager; every Worker needs the
// GI Stylise extension installed in its Blender (docs/farms.md):
//
//     blender --command extension install-file -r user_default -e gi_stylise-VERSION.zip
//
// The Worker reads Blender's `Saved: '…'` (the file produced), `Time: …` (a frame done) and
// `skipping existing frame` lines, which the engine's renders print as Cycles' do. The same
// command lines run under the headless command `python -m gistyle_addon.render`, which takes
// Blender's flags (tests/test_flamenco.py runs them).

const JOB_TYPE = {
    label: "GI Stylise Render",
    description: "Render frames with the GI Stylise engine (Blender extension gi_stylise)",
    settings: [
        // Settings for artists to determine:
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frame range to render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 1, propargs: {min: 1},
          description: "Number of frames to render in one Blender render task", visible: "submission" },

        // render_output_root + add_path_components determine the value of render_output_path.
        { key: "render_output_root", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Base directory of where render output is stored. Will have some job-specific parts appended to it" },
        { key: "add_path_components", type: "int32", required: true, default: 0, propargs: {min: 0, max: 32},
          visible: "submission",
          description: "Number of path components of the current blend file to use in the render output path" },
        { key: "render_output_path", type: "string", subtype: "file_path", editable: false,
          eval: "str(Path(abspath(settings.render_output_root), last_n_dir_parts(settings.add_path_components), jobname, '{timestamp}', '######'))",
          description: "Final file path of where render output will be saved (# is the frame number)" },

        // Automatically evaluated settings:
        { key: "blendfile", type: "string", required: true, description: "Path of the Blend file to render", visible: "web" },
        { key: "format", type: "string", required: true, eval: "C.scene.render.image_settings.file_format", visible: "web" },
        { key: "engine", type: "string", required: true, eval: "C.scene.render.engine", visible: "hidden",
          description: "Render engine of the scene (must be GISTYLE)" },
    ]
};

// Image formats GI Stylise's renders are written in (Blender's names).
const gistyleFormats = ["OPEN_EXR", "OPEN_EXR_MULTILAYER", "PNG", "TIFF", "JPEG"];

function compileJob(job) {
    print("GI Stylise Render job submitted");
    const settings = job.settings;
    if (settings.engine && settings.engine != "GISTYLE") {
        throw `the scene renders with ${settings.engine}, not GI Stylise (Render Properties > Render Engine)`;
    }
    if (gistyleFormats.indexOf(settings.format) < 0) {
        throw `GI Stylise writes ${gistyleFormats.join(", ")}, not "${settings.format}" (Output Properties > File Format)`;
    }
    const renderOutput = renderOutputPath(job);
    settings.render_output_path = renderOutput;      // the job shows the output actually used
    for (const task of authorRenderTasks(settings, renderOutput)) {
        job.addTask(task);
    }
}

// Do field replacement on the render output path.
function renderOutputPath(job) {
    const path = job.settings.render_output_path;
    if (!path) {
        throw "no render_output_path setting!";
    }
    return path.replace(/{([^}]+)}/g, (match, group0) => {
        switch (group0) {
        case "timestamp":
            return formatTimestampLocal(job.created);
        default:
            return match;
        }
    });
}

// The arguments after the .blend file of the render of `chunk` (Flamenco's "1-10" notation).
function renderArgs(settings, renderOutput, chunk) {
    return [
        "-E", "GISTYLE",
        "--render-output", renderOutput,
        "--render-format", settings.format,
        "--render-frame", chunk.replaceAll("-", ".."),   // Blender's frame range notation
    ];
}

function authorRenderTasks(settings, renderOutput) {
    const tasks = [];
    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const task = author.Task(`render-${chunk}`, "blender");
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: settings.blendfile,
            args: renderArgs(settings, renderOutput, chunk),
        }));
        tasks.push(task);
    }
    return tasks;
}
