//! The writer thread: copies the input's messages in log-time order, writes the solved
//! frames and the viewer channels, carries the attachments and metadata, and finishes the
//! file only after the metadata arrives.

use super::*;

/// The writer thread: copies input messages, writes the solved frames, and finishes the file
/// only after the metadata arrives (otherwise the temporary file is dropped).
/// What the writer thread needs for the viewer channels.
pub(super) struct VizSetup {
    pub(super) model: armcomfort_solver::Model,
    pub(super) up: [f64; 3],
    pub(super) marker_names: Vec<String>,
    pub(super) rate_hz: Option<f64>,
}

pub(super) fn write_output(
    mut w: OutputWriter,
    rx: std::sync::mpsc::Receiver<Batch>,
    back: std::sync::mpsc::SyncSender<Batch>,
    (joint_names, landmark_names, landmark_idx): (Vec<String>, Vec<String>, Vec<usize>),
    viz_setup: VizSetup,
    input: &Path,
) -> Result<Carried, PipelineError> {
    let mut viz: Option<VizWriter> = None;
    let mut last_viz: Option<u64> = None;
    let viz_period_ns = match viz_setup.rate_hz {
        Some(hz) if hz > 0.0 => Some((1e9 / hz) as u64),
        Some(_) => Some(0),
        None => None,
    };
    let mut markers: VecDeque<(u64, Vec<Option<[f64; 3]>>)> = VecDeque::new();
    let out_name = w.final_path().display().to_string();
    let schema = armcomfort_schemas::schema_data(armcomfort_schemas::names::MARKER_FRAME)
        .ok_or_else(|| PipelineError::file(&out_name, "internal: no MarkerFrame schema"))?;
    // The ROS 2 profile is all ros2msg/CDR: the measured landmarks as armcomfort_msgs, no
    // marker errors (no ROS type yet), and only the input's own ROS 2 channels copied.
    let ros2 = w.profile() == armcomfort_writer::Profile::Ros2;
    let mut cdr = armcomfort_writer::ros2::Cdr::default();
    let measured_ch = match ros2 {
        true => w.ros2_channel(MEASURED_TOPIC, armcomfort_writer::ros2::names::LANDMARKS)?,
        false => w.add_channel(
            MEASURED_TOPIC,
            armcomfort_schemas::names::MARKER_FRAME,
            "protobuf",
            &schema,
            "protobuf",
        )?,
    };
    let mut measured_msg = armcomfort_schemas::MarkerFrame {
        names: landmark_names.clone(),
        positions: vec![0.0; 3 * landmark_names.len()],
        occluded: vec![false; landmark_names.len()],
        ..Default::default()
    };
    let mut encoded = Vec::with_capacity(256);
    let mut channels: HashMap<u16, ChannelId> = HashMap::new();
    // Copied messages wait until the solved frames catch up, so the output stays in log-time
    // order; their number is bounded by the pipeline's delay, their bytes by `CopyQueue`.
    let mut queue: CopyQueue<ChannelId> = CopyQueue::default();
    let mut landmarks = vec![[0.0; 3]; landmark_names.len()];
    let mut meta = None;
    let mut schema_warnings: Vec<String> = Vec::new();
    // Buffers finished with, returned to the reading side with the next empty batch.
    let mut free_bytes: Vec<Vec<u8>> = Vec::new();
    let mut free_points: Vec<Vec<Option<[f64; 3]>>> = Vec::new();
    for mut batch in rx {
        for cmd in batch.cmds.drain(..) {
            match cmd {
                Cmd::Copy {
                    channel: c,
                    sequence,
                    log_time,
                    publish_time,
                    data,
                } => {
                    if ros2 && (c.message_encoding != "cdr" || c.schema_encoding != "ros2msg") {
                        continue;
                    }
                    let id = match channels.get(&c.id) {
                        Some(id) => *id,
                        None => {
                            let (schema, warning) = checked_schema(&c, input);
                            schema_warnings.extend(warning);
                            let id = w.copy_channel(
                                &c.topic,
                                &c.schema_name,
                                &c.schema_encoding,
                                &schema,
                                &c.message_encoding,
                                &c.metadata,
                            )?;
                            channels.insert(c.id, id);
                            id
                        }
                    };
                    if let Some(data) = queue
                        .push(id, sequence, log_time, publish_time, data)
                        .map_err(|e| spill_error(input, &e))?
                        && free_bytes.len() < 4096
                        && data.capacity() <= SPARE_MAX
                    {
                        free_bytes.push(data);
                    }
                }
                Cmd::Frame(o, frame_id) => {
                    while queue.front_time().is_some_and(|t| t <= o.log_time_ns) {
                        let Some(m) = queue.pop().map_err(|e| spill_error(input, &e))? else {
                            break;
                        };
                        w.copy_message(m.channel, m.sequence, m.log_time, m.publish_time, &m.data)?;
                        if free_bytes.len() < 4096 && m.data.capacity() <= SPARE_MAX {
                            free_bytes.push(m.data);
                        }
                    }
                    if ros2 {
                        armcomfort_writer::ros2::landmarks(
                            &mut cdr,
                            o.log_time_ns,
                            &frame_id,
                            &landmark_names,
                            o.measured.iter().copied(),
                        );
                        w.write_raw(measured_ch, o.log_time_ns, cdr.bytes())?;
                    }
                    measured_msg.timestamp =
                        Some(armcomfort_schemas::timestamp_from_nanos(o.log_time_ns));
                    measured_msg.frame_id.clear();
                    measured_msg.frame_id.push_str(&frame_id);
                    for (k, m) in o.measured.iter().enumerate() {
                        measured_msg.positions[3 * k..3 * k + 3]
                            .copy_from_slice(&m.unwrap_or([0.0; 3]));
                        measured_msg.occluded[k] = m.is_none();
                    }
                    if !ros2 {
                        encoded.clear();
                        prost::Message::encode(&measured_msg, &mut encoded)
                            .map_err(|e| PipelineError::file(&out_name, e.to_string()))?;
                        w.write_raw(measured_ch, o.log_time_ns, &encoded)?;
                    }
                    let s = &o.state;
                    let n = s.n;
                    for (k, &li) in landmark_idx.iter().enumerate() {
                        landmarks[k] = s.landmarks[li].into();
                    }
                    w.write_arm_frame(&ArmFrame {
                        log_time_ns: o.log_time_ns,
                        joint_names: &joint_names,
                        q: &s.q[..n],
                        qd: &s.qd[..n],
                        qdd: &s.qdd[..n],
                        tau: &s.tau[..n],
                        tau_max: &s.comfort.tau_max[..n],
                        comfort: &s.comfort.cl[..n],
                        arm_discomfort: s.comfort.dcl_star,
                        limiting_joint: s.comfort.limiting,
                        flags: s.flags,
                        landmark_names: &landmark_names,
                        landmarks: &landmarks,
                        frame_id: &frame_id,
                    })?;
                    if !ros2 {
                        w.write_marker_errors(
                            o.log_time_ns,
                            &landmark_names,
                            &o.marker_errors,
                            &o.tracked,
                        )?;
                    }
                    while markers.front().is_some_and(|m| m.0 < o.log_time_ns) {
                        if let Some((_, p)) = markers.pop_front()
                            && free_points.len() < 256
                        {
                            free_points.push(p);
                        }
                    }
                    let raw = markers
                        .front()
                        .filter(|m| m.0 == o.log_time_ns)
                        .map(|m| m.1.as_slice())
                        .unwrap_or(&[]);
                    let raw_names: &[String] = if raw.is_empty() {
                        &[]
                    } else {
                        &viz_setup.marker_names
                    };
                    let due = match viz_period_ns {
                        None => false,
                        Some(p) => last_viz.is_none_or(|t| o.log_time_ns >= t.saturating_add(p)),
                    };
                    if !due {
                        continue;
                    }
                    last_viz = Some(o.log_time_ns);
                    if viz.is_none() {
                        // The landmarks as calibrated, so the URDF arm meets /arm/landmarks.
                        let model = crate::calibrated::calibrated_model(
                            &viz_setup.model,
                            &o.state,
                            &o.base_rotation,
                        );
                        let urdf = armcomfort_writer::urdf::arm_urdf(&model, &model.name);
                        viz = Some(VizWriter::new(&mut w, &model, &urdf, &frame_id)?);
                    }
                    if let Some(v) = viz.as_mut() {
                        let r = o.base_rotation;
                        let predicted = [0, 1, 2, 3].map(|k| Some(landmarks[k]));
                        v.write_frame(
                            &mut w,
                            &VizFrame {
                                log_time_ns: o.log_time_ns,
                                q: &s.q[..n],
                                qd: &s.qd[..n],
                                qdd: &s.qdd[..n],
                                tau: &s.tau[..n],
                                comfort: &s.comfort.cl[..n],
                                limiting_joint: s.comfort.limiting,
                                arm_discomfort: s.comfort.dcl_star,
                                shoulder: landmarks[0],
                                base_rotation: [
                                    [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                                    [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                                    [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
                                ],
                                up: viz_setup.up,
                                predicted,
                                measured: o.measured,
                                marker_names: raw_names,
                                markers: raw,
                            },
                        )?;
                    }
                }
                Cmd::Markers(t, p) => markers.push_back((t, p)),
                Cmd::Metadata(m) => meta = Some(m),
            }
        }
        batch.spare_bytes.append(&mut free_bytes);
        batch.spare_points.append(&mut free_points);
        // A full return queue only loses the reuse.
        let _ = back.try_send(batch);
    }
    let Some(meta) = meta else {
        // The conversion failed; dropping `w` removes the temporary file.
        return Ok(Carried::default());
    };
    while let Some(m) = queue.pop().map_err(|e| spill_error(input, &e))? {
        w.copy_message(m.channel, m.sequence, m.log_time, m.publish_time, &m.data)?;
    }
    let mut carried = carry_side_records(&mut w, input)?;
    carried.warnings.splice(0..0, schema_warnings);
    w.write_metadata("armcomfort", meta)?;
    w.finish()?;
    Ok(carried)
}

/// The schema data to copy a channel with, and a warning when the input's cannot decode its
/// messages: a marker channel gets armcomfort's own MarkerFrame schema (its messages were
/// decoded with it), any other channel is copied as it is.
fn checked_schema(c: &ChannelInfo, input: &Path) -> (Vec<u8>, Option<String>) {
    let Some(problem) =
        armcomfort_schemas::schema_problem(&c.schema_name, &c.schema_encoding, &c.schema_data)
    else {
        return (c.schema_data.to_vec(), None);
    };
    let name = file_name(input);
    let marker = armcomfort_schemas::names::MARKER_FRAME;
    if c.schema_name == marker
        && c.schema_encoding == "protobuf"
        && let Some(ours) = armcomfort_schemas::schema_data(marker)
    {
        return (
            ours,
            Some(format!(
                "{name}: marker channel {}: {problem}; the output's copy carries armcomfort's \
                 own {marker} schema, so viewers decode it",
                c.topic
            )),
        );
    }
    (
        c.schema_data.to_vec(),
        Some(format!(
            "{name}: channel {} ({}): {problem}; copied as it is, so viewers will not decode \
             its messages",
            c.topic, c.schema_name
        )),
    )
}

/// What [`carry_side_records`] copied.
#[derive(Default)]
pub(super) struct Carried {
    pub(super) attachments: u64,
    pub(super) metadata: u64,
    pub(super) warnings: Vec<String>,
}

/// Copies the input's attachments (in 1 MiB pieces) and metadata records into the output. An
/// earlier conversion's `armcomfort` metadata and URDF attachment are left out: this
/// conversion writes its own.
fn carry_side_records(w: &mut OutputWriter, input: &Path) -> Result<Carried, PipelineError> {
    let name = file_name(input);
    let open = || {
        std::fs::File::open(input)
            .map_err(|e| PipelineError::file(&name, format!("cannot open: {e}")))
    };
    let side = armcomfort_reader::mcap_input::side_records(open()?, &name)?;
    let mut c = Carried {
        warnings: side.warnings,
        ..Carried::default()
    };
    for a in &side.attachments {
        // An earlier conversion's own attachment: this one writes it afresh (when it has
        // viewer channels).
        if a.name == armcomfort_writer::viz::URDF_ATTACHMENT {
            continue;
        }
        w.start_attachment(
            &a.name,
            &a.media_type,
            a.log_time,
            a.create_time,
            a.data_len,
        )?;
        let copied = armcomfort_reader::mcap_input::copy_range(
            open()?,
            &name,
            a.data_offset,
            a.data_len,
            1 << 20,
            |piece| w.attachment_bytes(piece).map_err(|e| e.to_string()),
        )?;
        copied.map_err(|e| {
            PipelineError::file(
                &name,
                format!(
                    "copying attachment {}: {e}",
                    armcomfort_reader::shown::name(&a.name)
                ),
            )
        })?;
        w.finish_attachment()?;
        c.attachments += 1;
    }
    for m in side.metadata {
        if m.name != "armcomfort" {
            w.write_metadata(&m.name, m.metadata)?;
            c.metadata += 1;
        }
    }
    Ok(c)
}
